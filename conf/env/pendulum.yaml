# Pendulum-v1: the quick check (TD3 learns it in about 15k steps); torque in [-2, 2].
# gymnasium sets no threshold for it; -200 is the usual mark of a swung-up, balanced pendulum.
id: Pendulum-v1
solve_threshold: -200.0
# Episodes are 200 steps: a 15k-step run has 75 of them, so the solved average runs over 10.
solve_window: 10
