"""What this CPU gives libtorch (the torch the learner links, torch==2.15.0): fp32 and bf16 GEMM
rates at the shapes of a PPO minibatch (256 samples, 2×512 and 2×256 layers) and of large
matrices, and the cost of the elementwise kernels an MLP update calls, per intra-op thread
count. The learner's update is bounded by these (README, "Learner throughput").

    $GAIT_PYTHON scripts/cpu_gemm.py [--threads 1 2]
"""

import argparse
import time

import torch


def per_call_seconds(f, budget_s=0.5):
    for _ in range(3):
        f()
    start, calls = time.perf_counter(), 0
    while time.perf_counter() - start < budget_s:
        f()
        calls += 1
    return (time.perf_counter() - start) / calls


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    print(f"torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}")
    shapes = [(256, 91, 512), (256, 512, 512), (256, 256, 256), (2048, 2048, 2048)]
    for threads in args.threads:
        torch.set_num_threads(threads)
        for kind in (torch.float32, torch.bfloat16):
            for m, k, n in shapes:
                a, b = torch.randn(m, k, dtype=kind), torch.randn(k, n, dtype=kind)
                budget = 0.5 if kind == torch.float32 or m < 1024 else 0.0
                if budget == 0.0:
                    continue  # a large bf16 GEMM without hardware bf16 takes seconds
                seconds = per_call_seconds(lambda: a @ b, budget)
                print(
                    f"threads {threads} {str(kind)[6:]:>8} GEMM {m}×{k}×{n}: "
                    f"{2 * m * k * n / seconds / 1e9:7.1f} GFLOP/s ({seconds * 1e3:.3f} ms)"
                )
        x, y = torch.randn(256, 512), torch.randn(256, 512)
        for name, f in [
            ("add", lambda: x + y),
            ("exp", lambda: torch.exp(x)),
            ("sigmoid", lambda: torch.sigmoid(x)),
            ("tanh", lambda: torch.tanh(x)),
        ]:
            print(f"threads {threads} {name} of 256×512: {per_call_seconds(f) * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
