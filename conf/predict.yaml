# python -m train.predict checkpoint=PATH input=FILE [sample_rate=HZ] [rpm=RPM] [reference=FILE] [out=FILE.csv]
checkpoint: null
input: null
sample_rate: null       # Hz; null: a WAV file's own (a file without one is an error)
rpm: null
variable: null          # MATLAB variable name (needed when the file holds several arrays)
reference: null         # a recording of the same machine healthy (model=tooth_cnn compares)
out: null               # a CSV file for every window's predictions and probabilities
eval_turns: null        # tsa_cnn: logits averaged over this many turns (null: the checkpoint's)
defaults:
  - override hydra/job_logging: disabled   # nothing written but what is asked for
  - _self_
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
