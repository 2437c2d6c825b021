# BipedalWalker-v3 (Box2D): 24 observations, 4 torques in [-1, 1]; solved at an average return of 300
# (gymnasium's reward_threshold, the schema's default solve_threshold).
id: BipedalWalker-v3
