# GAPS's defaults on fresh seeds (issue 28, `make gaps-study`): `tltlc train --algo gaps` on
# the paper's task, seeds 1000-1063, which no choice of the defaults saw (they were chosen
# on seeds 0-63: experiments/gaps.sweep.yaml).
format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: ../specs/paper/spec.tltl, world: ../specs/paper/world.yaml}
configs:
  defaults: {algo: gaps}
seeds: {count: 64, first: 1000}
episodes: 10000
evaluate: {episodes: 100}
report:
  title: "GAPS's defaults on the paper's task, fresh seeds 1000-1063"
  text: >-
    `tltlc train --algo gaps` with no other setting on specs/paper/, seeds 1000-1063
    (docs/learning.md, "GAPS's defaults"): the confirmation of defaults chosen on seeds
    0-63. The target: at least 80 % optimal.
