"""What a sweep's saved configuration records of its inputs, so that a resumed run can prove it
is the same sweep: the content of the map files and model files it runs from."""

from __future__ import annotations

import hashlib
from pathlib import Path

from guide_env.config import Config
from guide_env.domain import PREFIX, Domain
from harness import policies


def sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, in hex."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def map_hash(domain: Domain, world: Config) -> str:
    """A map file's SHA-256, or a generated map's content hash (``procedural:`` before it)."""
    if domain.path is None:
        return PREFIX + domain.load(world).content_hash()
    return sha256(domain.path)


def argument_files(policy: str) -> list[Path]:
    """Files a policy runs from (a trained model), for the saved config."""
    base, _, value = policy.partition(":")
    return policies.agent_class(base).argument_files(value)
