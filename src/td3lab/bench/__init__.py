"""``td3lab bench``: training speed on this machine, every figure measured side by side in one run.

Every td3lab and SB3 figure comes from the state a real run is in: a replay buffer already holding
``--prefill`` transitions (300k by default), past the warm-up, the evaluation off (it is reported apart,
from real runs, with ``--run-dir``). td3lab's end-to-end runs resume a real run whose warm-up filled the
buffer (uniformly random actions); the update alone and SB3 sample synthetic rows of the same size.

1. FLOPs of one update from the configured sizes; this machine's matrix-multiply rate on the update's
   own GEMM shapes (the best of allocating and preallocated ``out=`` products); the roofline.
2. The update alone, sampling batches from the filled buffer: the fast update that trains
   (td3_fast.FastTD3) and the readable one (td3.TD3), interleaved, as a fraction of the roofline.
3. td3lab end to end: a real ``td3lab-train`` process extending a completed run of ``--prefill`` steps (its
   warm-up, buffer kept), its loop timed phase by phase by the loop itself (``train.time_phases``): the
   phases add up to the step.
   The same with the seed study's schedule (train.update_every=episode: the episode's updates in one block
   at its end), alternated with per-step, and their ratio.
4. Stable-Baselines3's TD3 end to end, its buffer filled alike, identical hyperparameters (the
   ``bench`` extra), twice a repeat: at torch's defaults, and with denormals flushed
   (``torch.set_flush_denormal(True)``, as td3lab trains by default); td3lab / SB3 pair by pair over
   alternating runs, and the median, against each.
5. Two td3lab runs at once (one thread each): aggregate steps/s over one run alone.
6. The targets (2.0x SB3 default, 1.6x SB3 flushed, 75% of the roofline, 1.8x for two runs): met, or which
   phase holds the rest.
Every process uses the same number of torch threads (``--threads``, 1 by default).
``--study`` measures instead the mode a study trains in (``study``): two real runs at once, each in a study's config
(a 1M-row buffer, evaluations and checkpoints in the timed window), under each loop; the step split into groups.

One module a measurement: ``roofline`` (1, 2), ``end_to_end`` (3, 5, and ``--envs``), ``phases`` (the step
split into the loop's phases, and their groups), ``references`` (4), ``report`` (6 and the text), ``study``
(``--study``), ``cli`` (the whole run, ``bench_command``); ``common`` holds what they share. Nothing is imported
here, so that the SB3 worker (``python -m td3lab.bench.references``) starts without the rest.
"""
