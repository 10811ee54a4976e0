"""psmlab bench: GPU time per pass and accuracy for sweeps of settings (issue 6).

Data flows one way, each module importing only those above it:

  talk.py (+ talk_figures.toml)  the talk's figures, each citing its slide
  configs.py                     the sweeps, their labels, scenes and layered settings
  stats.py, progress.py          percentiles and Pareto fronts; the progress bar
  accuracy.py                    errors against the exact PSM and SSAO references
  measure.py                     timed frames of each configuration on the GPU
  probes.py                      the probes: copy bandwidth, texture rate, blend rate, atomics (shaders/bench/)
  cpu_profile.py                 the CPU side of a frame
  lookup.py, targets.py          reading a results document; the issue's targets
  calibration.py                 the texture-cache model fitted to the AO-step times
  run.py                         run_bench: the suites, into the results document
  merge.py                       --merge: runs of several suites as one document (fits the cache
                                 model where a run did not)
  plots.py, report.py            results.json, results.csv, tables.md (its tables also from
                                 atomic_rate, defaults, fill_rate, frame_suite, particle_paths, screen)
                                 and the plots

Beside the suites, the window's frame rate (issue 12): window_log.py (a window run's frame log),
window_run.py (the real window per particle count, under a private Xvfb or headless) and
xvfb_prefix.py (an Xvfb run from carried packages, for the GPU machine; docs/gpu-xvfb.sh).

``psmlab bench`` (app/commands/bench.py) calls ``run.run_bench`` and ``report.write_results``.
"""
