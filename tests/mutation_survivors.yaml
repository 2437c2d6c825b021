# Why each mutant that make mutation leaves alive stays alive: "equivalent: why" (no input tells it from the
# code) or "alive: why" (left on purpose). tests/mutation.py puts the reason beside the mutant in
# results/mutation/report.md; a survivor without one reads "unexplained". Names are mutmut's (module.x_function
# __mutmut_N), as `mutmut results` lists them at the commit the report names.

# analysis/paper.py
td3lab.analysis.paper.x_load_reference__mutmut_22: "equivalent: zip's strict over two columns of one table, always the same length"
td3lab.analysis.paper.x_load_reference__mutmut_25: "equivalent: zip's strict over two columns of one table, always the same length"
td3lab.analysis.paper.x_load_reference__mutmut_30: "equivalent: zip's strict over two columns of one table, always the same length"
td3lab.analysis.paper.x_load_reference__mutmut_39: "equivalent: groupby(sort=None) is falsy, as sort=False: the file's order either way"
td3lab.analysis.paper.x_comparison__mutmut_37: "equivalent: to_numpy(None) of evaluation means, already floats"
td3lab.analysis.paper.x_comparison__mutmut_42: "equivalent: to_numpy(None) of evaluation means, already floats"

# ship.py
td3lab.ship.x_ship__mutmut_109: "equivalent here: checkpoints are saved on the CPU, so map_location=None loads them where 'cpu' does (a run trained on cuda differs; no GPU in CI)"
td3lab.ship.x_ship__mutmut_112: "equivalent here: checkpoints are saved on the CPU, so map_location=None loads them where 'cpu' does (a run trained on cuda differs; no GPU in CI)"
td3lab.ship.x_ship__mutmut_110: "equivalent: a checkpoint holds tensors, numbers and plain containers, which weights_only=True (torch's default) loads as False does"
td3lab.ship.x_ship__mutmut_113: "equivalent: a checkpoint holds tensors, numbers and plain containers, which weights_only=True (torch's default) loads as False does"
td3lab.ship.x_ship__mutmut_118: "equivalent: a checkpoint holds tensors, numbers and plain containers, which weights_only=True (torch's default) loads as False does"

# buffer.py
"td3lab.buffer.xǁReplayBufferǁsample__mutmut_5": "equivalent here: device=None draws the indices on the CPU, where the buffer lives in every test (no GPU in CI)"
"td3lab.buffer.xǁReplayBufferǁsample__mutmut_9": "equivalent here: device omitted draws the indices on the CPU, where the buffer lives in every test (no GPU in CI)"
"td3lab.buffer.xǁReplayBufferǁsample__mutmut_6": "equivalent: torch.randint(high, size) is randint(0, high, size), the same draws from the same generator"
"td3lab.buffer.xǁReplayBufferǁsample__mutmut_20": "equivalent: zip's strict over b[:-1] and b[1:], one list's neighbours, always the same length"
"td3lab.buffer.xǁReplayBufferǁsample__mutmut_23": "equivalent: zip's strict over b[:-1] and b[1:], one list's neighbours, always the same length"
"td3lab.buffer.xǁReplayBufferǁsample__mutmut_27": "equivalent: zip's strict over b[:-1] and b[1:], one list's neighbours, always the same length"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_19": "equivalent: torch.empty without dtype is torch's default dtype, float32, which td3lab never changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_22": "equivalent: torch.empty without dtype is torch's default dtype, float32, which td3lab never changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_20": "equivalent here: torch.empty without a device allocates on the CPU, where the buffer lives in every test (no GPU in CI)"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_23": "equivalent here: torch.empty without a device allocates on the CPU, where the buffer lives in every test (no GPU in CI)"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_26": "equivalent in numbers: on the CPU the numpy view is a fast path; without it add writes the same float32 row through torch (copy_); only the time changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_27": "equivalent in numbers: on the CPU the numpy view is a fast path; without it add writes the same float32 row through torch (copy_); only the time changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_28": "equivalent in numbers: on the CPU the numpy view is a fast path; without it add writes the same float32 row through torch (copy_); only the time changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_29": "equivalent in numbers: on the CPU the numpy view is a fast path; without it add writes the same float32 row through torch (copy_); only the time changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_30": "equivalent in numbers: on the CPU the numpy view is a fast path; without it add writes the same float32 row through torch (copy_); only the time changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_31": "equivalent in numbers: on the CPU the numpy view is a fast path; without it add writes the same float32 row through torch (copy_); only the time changes"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_34": "equivalent: the staging row in float64 is cast to the float32 storage on write, the same float32 values (obs and actions are float32 already; a reward rounds once either way)"
"td3lab.buffer.xǁReplayBufferǁ__init____mutmut_36": "equivalent: the staging row in float64 is cast to the float32 storage on write, the same float32 values (obs and actions are float32 already; a reward rounds once either way)"
"td3lab.buffer.xǁReplayBufferǁadd__mutmut_16": "equivalent in numbers: on the CPU it takes the torch path (copy_) instead of the numpy view, writing the same row; only the time changes"
"td3lab.buffer.xǁReplayBufferǁadd__mutmut_18": "alive: the torch path of add is taken only by a buffer off the CPU (on a GPU); no GPU in CI"
"td3lab.buffer.xǁReplayBufferǁadd__mutmut_19": "alive: the torch path of add is taken only by a buffer off the CPU (on a GPU); no GPU in CI"
"td3lab.buffer.xǁReplayBufferǁsample_block__mutmut_5": "equivalent here: device omitted or None draws the indices on the CPU, where the buffer lives in every test (no GPU in CI)"
"td3lab.buffer.xǁReplayBufferǁsample_block__mutmut_9": "equivalent here: device omitted or None draws the indices on the CPU, where the buffer lives in every test (no GPU in CI)"
"td3lab.buffer.xǁReplayBufferǁsample_block__mutmut_6": "equivalent: torch.randint(high, size) is randint(0, high, size), the same draws from the same generator"
"td3lab.buffer.xǁReplayBufferǁsample_block__mutmut_21": "equivalent: zip's strict over b[:-1] and b[1:], one list's neighbours, always the same length"
"td3lab.buffer.xǁReplayBufferǁsample_block__mutmut_24": "equivalent: zip's strict over b[:-1] and b[1:], one list's neighbours, always the same length"
"td3lab.buffer.xǁReplayBufferǁsample_block__mutmut_28": "equivalent: zip's strict over b[:-1] and b[1:], one list's neighbours, always the same length"

# analysis/paper.py (by_loop and write_comparison, numbered at a3e6fee)
td3lab.analysis.paper.x_by_loop__mutmut_40: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_43: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_46: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_54: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_57: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_60: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_65: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_68: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_71: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_76: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_79: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_82: "equivalent: zip's strict over two columns of one table (or a list built from them), always the same length"
td3lab.analysis.paper.x_by_loop__mutmut_13: "equivalent: a run without train.warmup_updates reads None or NaN in place of False; neither is the string true"
td3lab.analysis.paper.x_by_loop__mutmut_15: "equivalent: a run without train.warmup_updates reads None or NaN in place of False; neither is the string true"
td3lab.analysis.paper.x_by_loop__mutmut_49: "equivalent: load_runs gives the runs table a RangeIndex, so the labels on the default index align the same"
td3lab.analysis.paper.x_by_loop__mutmut_51: "equivalent: load_runs gives the runs table a RangeIndex, so the labels on the default index align the same"
td3lab.analysis.paper.x_write_comparison__mutmut_36: "equivalent: the per-run table (its provenance) has no interval; n_boot there changes only the time of the summary it is not read from"
td3lab.analysis.paper.x_write_comparison__mutmut_43: "equivalent: the per-run table (its provenance) has no interval; n_boot there changes only the time of the summary it is not read from"
td3lab.analysis.paper.x_write_comparison__mutmut_87: "alive: only the figure's footer changes, the long provenance line for the short one (short=None is falsy); a footer's words are not read back from the saved image"
td3lab.analysis.paper.x_write_comparison__mutmut_89: "alive: only the figure's footer changes, the long provenance line for the short one; a footer's words are not read back from the saved image"
td3lab.analysis.paper.x_write_comparison__mutmut_90: "alive: only the figure's footer changes, the long provenance line for the short one; a footer's words are not read back from the saved image"
td3lab.analysis.paper.x_write_comparison__mutmut_104: "equivalent: to_csv(index=None) writes no index, as index=False does"

# loop.py
"td3lab.loop.xǁTrainerǁload_state_dict__mutmut_59": "alive: the CUDA RNG state is restored only from a checkpoint written on a GPU (its rng.cuda is not None); no GPU in CI"
"td3lab.loop.xǁTrainerǁload_state_dict__mutmut_60": "alive: the CUDA RNG state is restored only from a checkpoint written on a GPU (its rng.cuda is not None); no GPU in CI"
"td3lab.loop.xǁTrainerǁload_state_dict__mutmut_61": "alive: the CUDA RNG state is restored only from a checkpoint written on a GPU (its rng.cuda is not None); no GPU in CI"
"td3lab.loop.xǁTrainerǁload_state_dict__mutmut_62": "alive: the CUDA RNG state is restored only from a checkpoint written on a GPU (its rng.cuda is not None); no GPU in CI"
"td3lab.loop.xǁTrainerǁload_state_dict__mutmut_63": "alive: the CUDA RNG state is restored only from a checkpoint written on a GPU (its rng.cuda is not None); no GPU in CI"

# analysis/measures.py
td3lab.analysis.measures.x__value_bias_vs_baseline__mutmut_2: "equivalent: to_numpy(None) of a float column is already float"
td3lab.analysis.measures.x__value_bias_vs_baseline__mutmut_8: "equivalent: to_numpy(None) of a float column is already float"

# analysis/stats.py
td3lab.analysis.stats.x_final_score_of__mutmut_13: "equivalent: float('NAN') is NaN, as float('nan') is (the spelling is case-blind)"
td3lab.analysis.stats.x_final_score__mutmut_5: "equivalent: np.asarray without dtype=float, of evaluation means that are floats, or ints whose mean numpy takes as a float"
td3lab.analysis.stats.x_final_score__mutmut_7: "equivalent: np.asarray without dtype=float, of evaluation means that are floats, or ints whose mean numpy takes as a float"
td3lab.analysis.stats.x_final_score__mutmut_15: "equivalent: steps compared with a float threshold as ints or floats alike"
td3lab.analysis.stats.x_final_score__mutmut_17: "equivalent: steps compared with a float threshold as ints or floats alike"

# analysis/loops.py
td3lab.analysis.loops.x_loop_figures__mutmut_7: "equivalent: zip(strict=None) is zip(strict=False), None being falsy"
td3lab.analysis.loops.x_loop_figures__mutmut_10: "equivalent: zip without strict is zip(strict=False)"
