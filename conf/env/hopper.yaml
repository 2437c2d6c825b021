# Hopper-v5 (MuJoCo, the `mujoco` extra): 11 observations, 3 torques in [-1, 1]; an episode ends when the hopper
# falls (terminated) or at 1,000 steps. The TD3 paper's budget is 1M steps (the schema's train.total_steps);
# gymnasium's reward_threshold (3800) is the default solve_threshold.
id: Hopper-v5
