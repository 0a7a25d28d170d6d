"""GuideInit: when and whom a service robot should offer wayfinding guidance."""

__version__ = "0.1.0"
