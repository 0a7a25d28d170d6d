"""Learned guidance initiators: training (``train.py``) and trained policies as agents.

- :mod:`agents.policy`: the slot-scoring actor-critic network (PPO and MaskablePPO).
- :mod:`agents.wrappers`: the learning problem: choices only, held-out episode seeds.
- :mod:`agents.seeds`: which episodes are trained on, validated on and benchmarked.
- :mod:`agents.training`: a training run (checkpoints, evaluation, resume, learning curve);
  :mod:`agents.settings` its settings and hyperparameters, :mod:`agents.run_folder` its
  folder's configuration, checkpoints and evaluations, :mod:`agents.algorithms` PPO and
  MaskablePPO whose saves carry the model's description.
- :mod:`agents.model_file`: model files as data (description, weights, no unpickling).
- :mod:`agents.learned`: a trained model as an agent, ``harness.policies.make("ppo:II", env)``.
- ``agents/hyperparams/``: tuned hyperparameters per algorithm and domain (RL Zoo layout).
- ``agents/pretrained/``: the shipped models, one per built-in domain at 0.05 arrivals/s.

Everything but :mod:`agents.seeds` and :mod:`agents.wrappers` needs the ``rl`` extra (torch).
"""
