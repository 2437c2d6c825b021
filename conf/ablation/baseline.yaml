# @package _global_
name: baseline
description: "TD3 as in the paper: twin critics, policy delay 2, target smoothing N(0, 0.2) clipped to 0.5"
