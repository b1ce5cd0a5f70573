# python -m datagen out=PATH n_instances=N workers=W seed=S [group=option ...] [key=value ...]
# on Dask: executor=dask [dask.address=tcp://HOST:PORT] [dask.write=workers|client] (docs/scale-out.md)
defaults:
  - datagen_schema
  - pair: seed_dynamics
  - scenario: default
  - operating: default
  - domain: broad
  - override hydra/job_logging: stdout   # log lines on the console, no log file
  - _self_

out: outputs/dataset.h5
n_instances: 64
workers: 1
executor: processes        # processes | dask
dask:
  address: null            # tcp://HOST:PORT of a running scheduler; null: a LocalCluster
  n_workers: null          # LocalCluster worker processes (1 thread each); null: workers
  write: workers           # workers: shards into <out>.parts/ (shared filesystem) | client
  connect_timeout: 30.0    # s
seed: 0
shard_size: 8
windows_per_instance: 4
window_samples: 4096
record_duration: 0.5
transient: 0.05
sample_rate: 20000.0
channels: [housing_acceleration]   # any of housing_acceleration, dte, mesh_force, pinion_angle,
                                   # encoder_transmission_error (docs/dataset.md)
split_fractions: [0.7, 0.15, 0.15]
overwrite: false
keep_parts: false
progress: true
body: improved
method: exponential                # the integrator: exponential, or rk4 (docs/dynamics.md)

hydra:
  run:
    dir: .                 # nothing of Hydra's is written: no run folder, no log file
  sweep:
    dir: outputs/multirun/datagen/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
