# HalfCheetah-v5 (MuJoCo, the `mujoco` extra): 17 observations, 6 torques in [-1, 1]; episodes of 1,000 steps,
# never terminated early. The TD3 paper's budget is 1M steps (the schema's train.total_steps); gymnasium's
# reward_threshold (4800) is the default solve_threshold.
id: HalfCheetah-v5
