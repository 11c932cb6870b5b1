# Defaults shared by every experiment. An experiment file, conf/exp/<name>.yaml, overrides
# only what it changes; run one with `python -m replicate +exp=<name>`.
defaults:
  - node: body
  - agent: qlearning
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

# Which experiment runs (set by conf/exp/<name>.yaml).
experiment: null
# One integer seed; run i of stream k uses SeedSequence(seed, spawn_key=(i, k)).
seed: 0
# Independent runs per reward (the paper's experiments: 100).
n_seeds: 100
# If true, every run sees run 0's environment (activities, weather); only exploration varies.
fix_environment: false
# Rewards to compare: registry names (R1..R7) or path/to/file.py:function or module:function.
rewards: [R1, R2, R3, R4, R5]
# Parameters passed to every reward that names them (see replicate.rewards).
reward_params:
  beta: 0.3                        # paper: beta = 0.3 for Figure 3
  delta_b_reading: max_step_drain  # scaling of B_r(t) - B_r(t-1); or capacity_fraction
  r5_reading: consumption          # E in R5; or net_consumption, battery_difference
  rho: [1.0, 0.6, 0.3, 0.0]        # R6, paper: rho1..rho4 over the bands 75/50/25 %
# Experiment-specific options (see each conf/exp file).
options: {}
# Progress bars on standard error: null = when it is a terminal.
progress: null
# Skip a run whose folder already holds the same config's results by the same clean commit:
# null = in multirun sweeps only (an interrupted sweep resumes where it stopped).
skip_completed: null
paths:
  results: data/results   # data/results/<experiment>/ (relative to the working directory)
  figures: paper/figures  # paper/figures/<experiment>.png
  cache: data/cache       # computed inputs such as solar traces

hydra:
  run:
    dir: .
  # python -m replicate -m ...: every job writes into its own folder, named by its overrides
  # (portable: [A-Za-z0-9._=-] parts joined by "__", a short hash where a value needs more;
  # the overrides themselves are kept in the job's overrides.json and the sweep's index.csv)
  sweep:
    dir: data/sweeps/${experiment}
    subdir: ${replicate_job_folder:${hydra:overrides.task},${hydra:job.config.override_dirname.exclude_keys}}
  # failed jobs are recorded and the sweep goes on; at the end: index.csv and the exit code
  callbacks:
    replicate_sweep:
      _target_: replicate.cli.SweepCallback
  output_subdir: null
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [exp, progress, skip_completed, hydra.launcher.n_jobs]
