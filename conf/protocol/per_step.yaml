# @package _global_
# td3lab's loop, as today's reference implementations train (sfujim's TD3, SB3, CleanRL): one update a step,
# a time-limit cut bootstrapped, a uniform random warm-up. The schema's defaults: nothing to override.
