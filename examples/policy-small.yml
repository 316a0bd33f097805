# A small FTF policy for trying `feelforce train` on two CPU cores in seconds:
#   feelforce example-dataset --out examples/data/dataset
#   feelforce train examples/data/dataset --config examples/policy-small.yml --out examples/data/policy
# Leave `model:` out for the paper's model (width 256, 4 layers, 2 heads, history 10, chunk 20;
# ~1 training step/s at batch 64 on 2 cores: see docs/performance.md).
model:
  history: 10
  chunk: 20
  width: 64
  layers: 2
  heads: 2
  projector_hidden: 128
  head_hidden: 64
  mlp_ratio: 2
  dropout: 0.1
train:
  steps: 400
  batch: 32
  seed: 0
  validate_every: 20
  checkpoint_every: 200
  optimizer:
    lr: 0.002
    beta1: 0.9
    beta2: 0.999
    eps: 1.0e-8
    weight_decay: 0.0001
