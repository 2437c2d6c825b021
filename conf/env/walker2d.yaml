# Walker2d-v5 (MuJoCo, the `mujoco` extra): 17 observations, 6 torques in [-1, 1]; an episode ends when the walker
# falls (terminated) or at 1,000 steps. The TD3 paper's budget is 1M steps (the schema's train.total_steps);
# gymnasium sets no reward_threshold for it, so there is no solved bookkeeping (solve_threshold null).
id: Walker2d-v5
