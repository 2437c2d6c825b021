# Ant-v5 (MuJoCo, the `mujoco` extra): 105 observations (gymnasium v5 includes the contact forces), 8 torques in
# [-1, 1]; an episode ends when the torso leaves its healthy height range (terminated) or at 1,000 steps. The TD3
# paper's budget is 1M steps (the schema's train.total_steps); gymnasium's reward_threshold (6000) is the default
# solve_threshold.
id: Ant-v5
