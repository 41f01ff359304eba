"""Learning algorithms the pipeline uses: behavioural cloning and PPO (Stable-Baselines3)."""
