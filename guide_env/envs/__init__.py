"""The adapters users import, above the world and the drawing:

- :mod:`guide_env.envs.single`: the Gymnasium env of one robot on one map;
- :mod:`guide_env.envs.vector`: the native vector env that steps many such worlds in one call;
- :mod:`guide_env.envs.generated`: the same over a pool of generated buildings;
- :mod:`guide_env.envs.parallel`: the PettingZoo parallel env, one agent per robot;
- :mod:`guide_env.envs.codec`: the flat observation and action mask they share;
- :mod:`guide_env.envs.reset_options`: the episode seed a reset runs;
- :mod:`guide_env.envs.registration`: the Gymnasium ids (registered when ``guide_env`` is
  imported).
"""
