# The schema of every run is replicate.schema.Config, registered by the command line with the
# node, agent and options schemas; every default, unit and source is written once, in those
# dataclasses (reference: docs/config.md). This file chooses the config groups and Hydra's
# settings; an experiment file, conf/exp/<name>.yaml, overrides only what it changes. Run one
# with `python -m replicate +exp=<name>`.
defaults:
  - replicate_schema
  - node: body
  - agent: qlearning
  - options: none
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  # every combination of the swept values; a bad point fails alone (src/hydra_plugins/replicate_sweeper)
  - override hydra/sweeper: replicate

hydra:
  run:
    dir: .
  # python -m replicate -m ...: every sweep writes into its own folder, named by the sweep's
  # overrides, and every job into a folder of it named by the job's (portable: [A-Za-z0-9._=-]
  # parts joined by "__", a short hash where a value needs more; the overrides themselves are
  # kept in the job's overrides.json and the sweep's index.csv)
  sweep:
    dir: data/sweeps/${experiment}/${replicate_sweep_folder:${hydra.overrides.task},${hydra.job.config.override_dirname.exclude_keys}}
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
