# BipedalWalker-v3 (Box2D): 24 observations, 4 torques in [-1, 1]; solved at an average return of 300.
id: BipedalWalker-v3
solve_threshold: 300.0
