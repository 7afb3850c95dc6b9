"""SIS throughput (particle-steps/s) against a straightforward numpy reference, and the time of a
full inference of a 5-minute demonstration.

Run: .venv/bin/python benchmarks/bench_sis.py [--plot docs/bench/inference-sis.png] [--full-only]

``--full-only`` skips the throughput table (a minute of the reference sampler) and times the
full inference alone: what to run in turn against older code on a shared machine."""

from __future__ import annotations

import math
import platform
import time

import numpy as np

from inspectlang.inference.sis import GoalPrior, SISConfig, run_sis

STEPS = 3000
SIZES = (1000, 5000, 20000)
BOX = ((0.0, 0.0), (20.0, 20.0))


def reference_sis(xy, vel, n, config: SISConfig, rng: np.random.Generator):
    """Per-step numpy SIS the way one first writes it: uniform goal draws, Generator.choice."""
    low, high = np.asarray(BOX[0]), np.asarray(BOX[1])
    goal = rng.uniform(low, high, (n, 2))
    gain = np.exp(rng.uniform(math.log(config.kp_min), math.log(config.kp_max), n))
    neff = np.empty(len(xy))
    for t in range(len(xy)):
        keep = rng.random(n) < config.p_keep
        fresh = ~keep
        goal[keep] += math.sqrt(config.q_x) * rng.standard_normal((keep.sum(), 2))
        gain[keep] = np.maximum(gain[keep] + math.sqrt(config.q_kp) * rng.standard_normal(keep.sum()),
                                config.kp_min)
        goal[fresh] = rng.uniform(low, high, (fresh.sum(), 2))
        gain[fresh] = np.exp(rng.uniform(math.log(config.kp_min), math.log(config.kp_max), fresh.sum()))
        residual = vel[t] - gain[:, None] * (goal - xy[t])
        logw = -0.5 * (residual ** 2).sum(1) / config.r
        w = np.exp(logw - logw.max())
        w /= w.sum()
        neff[t] = 1.0 / np.sum(w * w)
        idx = rng.choice(n, n, p=w)
        goal, gain = goal[idx], gain[idx]
    return neff


def five_minute_trace():
    from inspectlang.sim.operator import record_demo

    demo = record_demo("mixed", "2 3 4 1 4 3 2 1 2 3 4", seed=0)
    return demo


def throughput_table(xy, vel):
    """Best of 3 runs each (1 at N = 20,000), ours and the reference interleaved: a shared
    machine's load then hits both alike."""
    rows = []
    for n in SIZES:
        config = SISConfig(n_particles=n)
        prior = GoalPrior.uniform(*BOX, STEPS, np.random.default_rng(0))
        run_sis(xy[:50], vel[:50], prior, config, np.random.default_rng(0))  # compile / warm caches
        t_ours = t_ref = math.inf
        for repeat in range(3 if n <= 5000 else 1):
            start = time.perf_counter()
            ours = run_sis(xy, vel, prior, config, np.random.default_rng(1 + repeat))
            t_ours = min(t_ours, time.perf_counter() - start)
            start = time.perf_counter()
            ref = reference_sis(xy, vel, n, config, np.random.default_rng(1 + repeat))
            t_ref = min(t_ref, time.perf_counter() - start)
        rows.append((n, n * STEPS / t_ours, n * STEPS / t_ref, t_ours, t_ref,
                     float(ours.neff.mean()) / n, float(ref.mean()) / n))
    return rows


def full_inference(demo):
    import torch

    from inspectlang.inference import attribution
    from inspectlang.inference.build import InferenceConfig, infer, shipped_network_path

    torch.set_num_threads(1)
    net = attribution.load(shipped_network_path())
    times = {}
    for method in ("ours", "baseline"):
        infer([demo], attribution=net, baseline=method == "baseline", progress=False)  # warm-up
        best = cpu = math.inf
        for _ in range(3):
            start, start_cpu = time.perf_counter(), time.process_time()
            result = infer([demo], attribution=net, baseline=method == "baseline",
                           config=InferenceConfig(), progress=False)
            best = min(best, time.perf_counter() - start)
            # CPU seconds too: on a shared machine they move less with the others' load
            cpu = min(cpu, time.process_time() - start_cpu)
        times[method] = (best, cpu, " ".join(result.demos[0].sequence))
    return times


def stage_times(demo) -> dict[str, float]:
    """Seconds per stage of ours on one demonstration (warm), the way infer() runs them."""
    import torch

    from inspectlang.inference import attribution
    from inspectlang.inference.build import InferenceConfig, NetSaliency, shipped_network_path, trace_of
    from inspectlang.inference.prior import build_prior
    from inspectlang.inference.segment import neff_peaks, split_and_cluster

    torch.set_num_threads(1)
    config = InferenceConfig()
    saliency_of = NetSaliency(attribution.load(shipped_network_path()))
    trace = trace_of(demo)
    steps = np.arange(0, len(trace.t), config.prior.stride)
    out = {}
    for _ in range(2):  # the first pass warms caches and compiled kernels
        rng = np.random.default_rng(0)
        clock = time.perf_counter()
        saliency = saliency_of(trace, steps)
        out["saliency maps"] = time.perf_counter() - clock
        clock = time.perf_counter()
        prior = build_prior(trace.xy, trace.deck, config.prior, rng, saliency)
        out["prior (Algorithm 2)"] = time.perf_counter() - clock
        clock = time.perf_counter()
        result = run_sis(trace.xy, trace.velocity, prior, config.sis, rng)
        out["SIS"] = time.perf_counter() - clock
        clock = time.perf_counter()
        peaks = neff_peaks(result.neff, config.sis.n_particles, config.segment)
        goals = result.mean_goal[peaks].astype(np.float64)
        split_and_cluster(goals, saliency.at(peaks // config.prior.stride, goals), config.segment)
        out["peaks + clustering"] = time.perf_counter() - clock
    return out


def print_throughput(demo) -> list:
    """The throughput table on the first STEPS steps of the demonstration; its rows."""
    xy = np.resize(demo.xy, (STEPS, 2)) if len(demo.t) < STEPS else demo.xy[:STEPS]
    vel = np.resize(demo.velocity[:, :2], (STEPS, 2)) if len(demo.t) < STEPS else demo.velocity[:STEPS, :2]
    print(f"trace: {STEPS} steps of a scripted demonstration on 'mixed'; uniform goal prior for both\n")
    print("| N | ours (M particle-steps/s) | reference (M/s) | speed-up | ours (s) | reference (s) "
          "| mean N_eff/N ours | reference |")
    print("|---|---|---|---|---|---|---|---|")
    rows = throughput_table(xy, vel)
    for n, ours, ref, t_ours, t_ref, e_ours, e_ref in rows:
        print(f"| {n} | {ours / 1e6:.1f} | {ref / 1e6:.2f} | {ours / ref:.1f}x | {t_ours:.2f} | {t_ref:.2f} "
              f"| {e_ours:.3f} | {e_ref:.3f} |")
    return rows


def main() -> None:
    import sys

    plot = sys.argv[sys.argv.index("--plot") + 1] if "--plot" in sys.argv else None
    demo = five_minute_trace()
    print(f"# SIS benchmark ({platform.machine()}, {platform.python_version()}, {time.strftime('%Y-%m-%d')})")
    rows = None if "--full-only" in sys.argv else print_throughput(demo)
    print(f"\nfull inference of a {demo.duration:.0f} s demonstration ({len(demo.t)} steps), "
          "2,000 particles, shipped attribution network, best of 3:")
    for method, (seconds, cpu, sequence) in full_inference(demo).items():
        print(f"- {method}: {seconds:.2f} s, CPU {cpu:.2f} s  (sequence: {sequence})")
    print(f"  route: {' '.join(demo.truth.route)}")
    print("  ours by stage: " + ", ".join(f"{k} {v:.2f} s" for k, v in stage_times(demo).items()))
    if plot and rows:
        from inspectlang.plots.inference import throughput_figure

        throughput_figure([(r[0], r[1], r[2]) for r in rows], plot)
        print(f"wrote {plot}")


if __name__ == "__main__":
    main()
