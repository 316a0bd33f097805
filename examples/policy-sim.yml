# The training recipe of `feelforce demo` (and of the simulator's table): the small model of
# policy-small.yml, trained longer. ~20 steps/s on 2 CPU cores.
#   feelforce train DATASET --config examples/policy-sim.yml --out POLICY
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
  steps: 2000
  batch: 32
  seed: 0
  validate_every: 100
  checkpoint_every: 500
  optimizer:
    lr: 0.002
    beta1: 0.9
    beta2: 0.999
    eps: 1.0e-8
    weight_decay: 0.0001
