"""blockrun's benchmark suite: ``python -m benchmarks`` (see benchmarks/README.md).

One module per workload: `bench_chain` (the 100-block chain against hand-written baselines,
bdsim and PathSim), `bench_quad` (the flagship quad_fl.yaml), `bench_batch` (quad_fl.yaml
batched over N instances) and `bench_startup` (command start-up). `quad_baseline` holds the
hand-written baselines of quad_fl.yaml; `chain` the chain workload itself.
"""
