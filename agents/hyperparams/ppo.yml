# PPO hyperparameters per environment id, in the RL Zoo's layout. Keys other than
# the environment ones below go to stable_baselines3.PPO (see agents/training.py).
#   reward_scale       rewards (pedestrian seconds) are multiplied by this for learning
#   eval_freq          timesteps between evaluations on the held-out validation episodes
#   n_eval_episodes    validation episodes per evaluation (the same ones every time)
#   checkpoint_freq    timesteps between checkpoints (what an interrupted run resumes from)
#   warm_start_*       before PPO, fit the policy to hindsight labels from this many pi-Now
#                      episodes (0: none), epochs, logit unit tau [s] and keep-course
#                      threshold [s]: see agents/warmstart.py
# A timestep is one decision where the robot has a choice (agents/wrappers.py: ChoicesOnly).
default: &default
  n_envs: 32
  vec_env: native
  n_timesteps: 250000
  policy: SlotPolicy
  policy_kwargs: {hidden: 64}
  learning_rate: 1.0e-4
  n_steps: 256
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.003
  vf_coef: 0.5
  max_grad_norm: 0.5
  reward_scale: 0.01
  eval_freq: 20000
  n_eval_episodes: 50
  checkpoint_freq: 10000
  warm_start_episodes: 1000
  warm_start_epochs: 20
  warm_start_tau: 20.0
  warm_start_threshold: 0.0

GuideInit-DomainI-v0:
  <<: *default

GuideInit-DomainII-v0:
  <<: *default

GuideInit-DomainIII-v0:
  <<: *default

GuideInit-Custom-v0:
  <<: *default

GuideInit-DomainI-v1:
  <<: *default

GuideInit-DomainII-v1:
  <<: *default

GuideInit-DomainIII-v1:
  <<: *default

GuideInit-Custom-v1:
  <<: *default
