#!/usr/bin/env python3
"""BENCHMARKS.md from a results directory (`bench_tools.py report`, run by
scripts/bench.sh): the criterion medians, the instruction counts
(callgrind, QEMU on the Cortex-M4F) and the order-n step, with each target's
verdict. Standard library only.
"""
import json
import os
import re

LIBM = re.compile(r"^(__)?(ieee754_)?(exp|expf|cos|cosf|sin|sinf|sincos|sincosf|tanh|tanhf|expm1|expm1f|log|logf|fma)(_fma)?(@.*)?$")


def is_libm(row):
    """A profile row `file: function` that is the C maths library."""
    return bool(LIBM.match(row.split(": ", 1)[-1]))


def load(path, default=None):
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        return default


def criterion_results(root):
    """{full_id: median ns} from CRITERION_HOME."""
    res = {}
    for dirpath, _, files in os.walk(root):
        if os.path.basename(dirpath) == "new" and "benchmark.json" in files:
            b = load(os.path.join(dirpath, "benchmark.json"))
            e = load(os.path.join(dirpath, "estimates.json"))
            med = e["median"]
            res[b["full_id"]] = {
                "median_ns": med["point_estimate"],
                "lo_ns": med["confidence_interval"]["lower_bound"],
                "hi_ns": med["confidence_interval"]["upper_bound"],
                "mad_ns": e["median_abs_dev"]["point_estimate"],
            }
    return res


def fmt_time(ns):
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.3f} us"
    return f"{ns:.1f} ns"


def verdict(value, target):
    ok = value <= target
    return f"{value / target:.2f} of target: {'**met**' if ok else '**missed**'}"


def loop_overhead(cg):
    prof = cg.get("profiles", {}).get("bsdfc/f64", [])
    return sum(c for c, f in prof if "run_steps" in f)



ORDER_N_CASES = ["n2-exact", "n2-filtered", "n3-exact", "n3-filtered", "n4-exact", "n4-filtered"]


def order_n_section(w, crit, cg, m4, m4d):
    """The order-n controller (StrictSmc): every measurement of one step, and how it grows with n."""
    if not any(f"order_n_step/f64/{c}" in crit for c in ORDER_N_CASES) and not (m4 and "n2-exact" in m4["steps"]):
        return
    w("## Order n (`StrictSmc`, issue 14)")
    w("")
    w(
        "One step of the order-n controller on the configurations of `benches/common/order_n_configs.rs`: "
        "`n2` is the paper's BSDFC controller as an order-2 configuration (exact mode: the same law as "
        "`BacksteppingSmc`), `n3` the motor-link controller and `n4` the flexible-joint one, each built "
        "from the Scorbot's constants in one call (`StrictConfig::motor_link`, 2 mH; "
        "`StrictConfig::flexible_joint`, 100 Nm/rad, 0.02 kg m^2: the shipped designs), all BSDFC, "
        "fed the shared trajectory with its first n derivatives. Exact: the virtual controls' derivatives "
        "by nested dual numbers (depth n - 1); filtered: command filters at omega_n T = 1."
    )
    w("")
    w("| case | host f64 median | host f32 median | x86-64 instructions f64 | x86-64 instructions f32 | Cortex-M4F instructions f32 | Cortex-M4F f64 (software double) | M4F stack f32 (bytes) |")
    w("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    on = cg.get("order_n", {}) if cg else {}
    for c in ORDER_N_CASES:
        a, b = crit.get(f"order_n_step/f64/{c}"), crit.get(f"order_n_step/f32/{c}")
        ca, cb = on.get(f"{c}/f64"), on.get(f"{c}/f32")
        ma = m4["steps"].get(c) if m4 else None
        md = m4d["steps"].get(c) if m4d else None
        st = (m4 or {}).get("stack_by_case", {}).get(c)
        t = lambda x: fmt_time(x["median_ns"]) if x else "-"
        n1 = lambda x, k: f"{x[k]:,.1f}" if x else "-"
        n0 = lambda x, k: f"{x[k]:,.0f}" if x else "-"
        cols = [t(a), t(b), n1(ca, "per_step"), n1(cb, "per_step"), n1(ma, "instr_per_step"), n0(md, "instr_per_step"), str(st) if st is not None else "-"]
        w(f"| {c} | " + " | ".join(cols) + " |")
    w("")
    if m4 and all(c in m4["steps"] for c in ORDER_N_CASES):
        g = lambda c: m4["steps"][c]["instr_per_step"]
        w(
            "Growth with n (Cortex-M4F f32 instructions): exact "
            f"n3/n2 = {g('n3-exact') / g('n2-exact'):.2f}, n4/n3 = {g('n4-exact') / g('n3-exact'):.2f}; "
            f"command-filtered n3/n2 = {g('n3-filtered') / g('n2-filtered'):.2f}, n4/n3 = {g('n4-filtered') / g('n3-filtered'):.2f}. "
            "The exact mode evaluates step 1 on numbers of 3^(n-1) reals (each nesting level carries a value "
            "and two tangents), so its cost grows about geometrically with n; the filtered mode adds one "
            "second-order filter and one compensation state per step, so it grows about linearly. The designs "
            "differ too (each runs one FWNN, on its last channel; n4's friction laws are off, their gate 0), "
            "so the ratios mix both effects."
        )
        w("")

# The exact instruction counts of the BSDFC step before the sensor model and
# the robust order-n form (issue 29), from BENCHMARKS.md of tree 2e59585
# (2026-12-18): the bound of "within 5 % of today's".
BEFORE_SENSOR = {
    "tree": "2e59585",
    "host_bsdfc_f64_instructions": 3444.2,
    "m4_bsdfc_f32_instructions": 2912.4,
}


def report(d):
    meta = load(os.path.join(d, "meta.json"), {})
    cg = load(os.path.join(d, "callgrind.json"), {})
    m4 = load(os.path.join(d, "m4-f32.json"))
    m4d = load(os.path.join(d, "m4-f64.json"))
    elf32 = load(os.path.join(d, "m4-f32-elf.json"))
    crit = criterion_results(os.path.join(d, "criterion"))
    out = []
    w = out.append

    w("# Benchmarks")
    w("")
    w(
        "Written by `scripts/bench.sh` from fresh runs; do not edit by hand. Issue 6 sets the "
        "targets. Wall-clock figures are criterion medians on a shared machine (they move by tens "
        "of percent between runs); instruction counts are exact and repeat to the instruction."
    )
    w("")
    w(f"* Date: {meta.get('date', '?')}")
    w(f"* Machine: {meta.get('cpu', '?')}, {meta.get('cores', '?')} logical cores, {meta.get('mem', '?')}; {meta.get('os', '?')}")
    if meta.get("load"):
        w(f"* Load average (1, 5, 15 min) when the run started: {meta['load']} (other work on the machine slows the wall-clock figures, not the instruction counts)")
    w(f"* Toolchain: {meta.get('rustc', '?')}; valgrind {meta.get('valgrind', '?')}; {meta.get('qemu', '?')}")
    w(f"* Tree: {meta.get('git', '?')}")
    w(f"* Command: `{meta.get('command', 'scripts/bench.sh')}`")
    for part in ("tune", "cli", "logsize", "callgrind", "criterion", "logging"):
        if meta.get(f"{part}_git"):
            w(f"* Re-run since with `BENCH_ONLY={part} scripts/bench.sh`: on {meta[f'{part}_git']} ({meta.get(f'{part}_date', '?')})")
    w("")

    # targets
    w("## Targets")
    w("")
    w("| target | measured | verdict |")
    w("| --- | --- | --- |")
    step = crit.get("controller_step/f64/bsdfc")
    if step:
        w(f"| host BSDFC step (f64), median <= 1 us | {fmt_time(step['median_ns'])} | {verdict(step['median_ns'], 1000.0)} |")
    hb = cg.get("runs", {}).get("bsdfc/f64")
    if hb:
        w(f"| host BSDFC step (f64) <= 3,500 instructions | {hb['per_step']:,.1f} instructions | {verdict(hb['per_step'], 3500.0)} |")
    if m4:
        s = m4["steps"]["bsdfc"]
        w(f"| Cortex-M4F BSDFC step (f32) <= 3,000 instructions | {s['instr_per_step']:,.1f} instructions | {verdict(s['instr_per_step'], 3000.0)} |")
    if elf32 is not None:
        n = len(elf32["soft_double_symbols"])
        w(f"| Cortex-M4F f32 build: no software double precision (`__aeabi_d*`) | {n} soft-double symbols in the binary | {'**met**' if n == 0 else '**missed**'} |")
    tt = load(os.path.join(d, "tune-time.json"))
    if tt:
        per = tt["median_secs"] / tt["evaluations"] * 1e3
        w(f"| `bsmc tune -s paper-sim -p bsdfc`, 300 evaluations, <= 60 s (median of 5 runs, {tt['threads']} threads, tree {tt['git']}) | {tt['median_secs']:.2f} s ({per:.1f} ms per evaluation; RMS error {tt['shipped_rms']:.3e} -> {tt['tuned_rms']:.3e} rad) | {verdict(tt['median_secs'], 60.0)} |")
    o4 = crit.get("order_n_step/f64/n4-filtered")
    if o4:
        w(f"| host command-filtered n = 4 step (f64), median <= 1 us | {fmt_time(o4['median_ns'])} | {verdict(o4['median_ns'], 1000.0)} |")
    if m4 and "n4-filtered" in m4["steps"]:
        s = m4["steps"]["n4-filtered"]
        w(f"| Cortex-M4F command-filtered n = 4 step (f32) <= 8,000 instructions | {s['instr_per_step']:,.1f} instructions | {verdict(s['instr_per_step'], 8000.0)} |")
    cl = crit.get("closed_loop/paper-sim/bsdfc")
    if cl:
        w(f"| 20 s `paper-sim` closed loop (BSDFC) <= 20 ms | {fmt_time(cl['median_ns'])} ({20e9 / cl['median_ns']:,.0f}x real time) | {verdict(cl['median_ns'], 20e6)} |")
    # issue 34: the adaptive integrator against the RK4 sub-steps, same bench run
    cr = crit.get("closed_loop/paper-sim/bsdfc/rk4")
    if cl and cr:
        ratio = cl["median_ns"] / cr["median_ns"]
        w(f"| the same closed loop on the adaptive integrator <= 0.5x of it on the 0.1 ms RK4 sub-steps (`/rk4`, {fmt_time(cr['median_ns'])}) | {fmt_time(cl['median_ns'])} ({ratio:.3f}x: {1 / ratio:.2f}x faster) | {verdict(ratio, 0.5)} |")
    # issue 29: the sensor model and the robust order-n form cost at most 5 %;
    # measured on RK4, whose work does not depend on the voltage
    cs = crit.get("closed_loop/paper-sim/bsdfc/rk4/sensor")
    if cr and cs:
        ratio = cs["median_ns"] / cr["median_ns"]
        w(f"| the RK4 closed loop through the sensor model (16 bits, noise, 1-sample latency) <= 1.05x of it | {fmt_time(cs['median_ns'])} ({ratio:.3f}x) | {verdict(ratio, 1.05)} |")
    ca = crit.get("closed_loop/paper-sim/bsdfc/sensor")
    if cl and ca:
        w(f"| (no target) the adaptive closed loop through the same sensor model | {fmt_time(ca['median_ns'])} ({ca['median_ns'] / cl['median_ns']:.2f}x: the noisier voltage costs the plant more steps) | - |")
    # issue 34: through the CLI
    pl = load(os.path.join(d, "plain-loop.json"))
    if pl:
        w(f"| through the CLI, a 20 s `paper-sim` run >= 100x faster than a plain Python loop of the same physics (RK4, 0.1 ms; the state a numpy array, as such loops are written and as the issue's 2,083 ms loop ran; `python/benches/plain_loop.py`, median of {pl['pairs']} pairs) | {pl['cli_ms']:.1f} ms against {pl['plain_numpy_ms']:.0f} ms: {pl['ratio_numpy']:.0f}x | {'**met**' if pl['ratio_numpy'] >= 100 else '**missed**'} |")
        w(f"| (no target) the same against the loop hand-tuned for CPython (three floats, tuples, local names) | {pl['cli_ms']:.1f} ms against {pl['plain_scalar_ms']:.0f} ms: {pl['ratio_scalar']:.0f}x | - |")
    lc = load(os.path.join(d, "cli-logging.json"))
    if lc:
        sets = lc.get("sets") or []
        # the headline is the median set (cli_logging_cost.py): say what the others measured
        what = ""
        if len(sets) > 1:
            each = ", ".join(f"{x['ratio']:.2f}x" for x in sets)
            within = sum(x["ratio"] <= 1.5 for x in sets)
            what = f", the median of {len(sets)} sets made one after the other ({each}; {within} of {len(sets)} within 1.5x)"
        that = " in that set" if len(sets) > 1 else ""
        if lc.get("pair_ratio_min"):
            what += f"; the pairs' own ratios{that} {lc['pair_ratio_min']:.2f}x to {lc['pair_ratio_max']:.2f}x"
        if lc.get("two_at_once_ratio"):
            what += f"; two unlogged runs at once took {lc['two_at_once_ratio']:.2f}x one run's time{that}"
            if len(sets) > 1:
                what += " (" + ", ".join(f"{x['two_at_once_ratio']:.2f}x" for x in sets) + " in the sets)"
        w(f"| `bsmc run --mcap` of that run <= 1.5x the unlogged run's wall time (`scripts/cli_logging_cost.py`, median of {lc['pairs']} pairs) | {lc['mcap_ms']:.1f} ms against {lc['plain_ms']:.1f} ms: {lc['ratio']:.2f}x{what} | {verdict(lc['ratio'], 1.5)} |")
    if hb:
        ratio = hb["per_step"] / BEFORE_SENSOR["host_bsdfc_f64_instructions"]
        w(f"| host BSDFC step (f64) instructions <= 1.05x of before the sensor model ({BEFORE_SENSOR['host_bsdfc_f64_instructions']:,.1f}, tree {BEFORE_SENSOR['tree']}) | {hb['per_step']:,.1f} ({ratio:.3f}x) | {verdict(ratio, 1.05)} |")
    if m4:
        s = m4["steps"]["bsdfc"]
        ratio = s["instr_per_step"] / BEFORE_SENSOR["m4_bsdfc_f32_instructions"]
        w(f"| Cortex-M4F BSDFC step (f32) instructions <= 1.05x of before the sensor model ({BEFORE_SENSOR['m4_bsdfc_f32_instructions']:,.1f}) | {s['instr_per_step']:,.1f} ({ratio:.3f}x) | {verdict(ratio, 1.05)} |")
    w("")

    # criterion
    w("## Wall clock (criterion medians)")
    w("")
    w(f"`{meta.get('criterion_command', 'cargo bench')}`; 95 % confidence interval of the median in brackets.")
    w("")
    w("| benchmark | median | 95 % CI | what |")
    w("| --- | --- | --- | --- |")
    what = {
        "controller_step": "one `BacksteppingSmc::step`, paper simulation gains",
        "order_n_step": "one `StrictSmc::step` of order n (see Order n below)",
        "fwnn_regressor": "channel-2 FWNN, 7 rules x 2 inputs",
        "friction_observer": "friction observer of one step",
        "plant_period": "one 2 ms plant period (`/rk4`: 20 RK4 sub-steps; `/adaptive`: the default integrator)",
        "closed_loop": "20 s paper-sim run (10,000 steps; adaptive steps, `/rk4`: 200,000 RK4 sub-steps)",
        "closed_loop_20s": "20 s paper-sim run with/without MCAP logging (see below)",
        "log_step": "one step's five records logged (see below)",
    }
    for k in sorted(crit, key=lambda s: (list(what).index(s.split("/")[0]) if s.split("/")[0] in what else 99, s)):
        c = crit[k]
        w(f"| `{k}` | {fmt_time(c['median_ns'])} | [{fmt_time(c['lo_ns'])}, {fmt_time(c['hi_ns'])}] | {what.get(k.split('/')[0], '')} |")
    w("")
    base = crit.get("closed_loop_20s/simulate")
    if base:
        w("### What MCAP logging adds (`cargo bench --bench logging`)")
        w("")
        w("20 s `paper-sim` BSDFC runs, every step logged on all five channels into memory (`/file`: into a file). `simulate+log` logs on the loop's thread (the total work logging adds); `simulate+background-log` uses a `BackgroundLogger`, what `bsmc run --realtime --mcap` uses (encoding, compression and I/O on a writer thread: the loop's thread only copies each step's records); `simulate+log-on-thread` is what a simulated `bsmc run --mcap` uses, a `Logger` encoding on the loop's thread with compression and I/O on a thread of their own (`Logger::compress_on_thread`: the work split over the two cores), and `/file` that path into a file, as the CLI writes it.")
        w("")
        w("| run | median | added by logging, relative to the simulation |")
        w("| --- | --- | --- |")
        for k in sorted(x for x in crit if x.startswith("closed_loop_20s/")):
            m = crit[k]["median_ns"]
            extra = "" if k.endswith("/simulate") else f"{(m - base['median_ns']) / base['median_ns']:.2f}x"
            w(f"| `{k}` | {fmt_time(m)} | {extra} |")
        w("")
        bg, th = crit.get("closed_loop_20s/simulate+background-log/zstd/file"), crit.get("closed_loop_20s/simulate+log-on-thread/zstd/file")
        if bg and th:
            faster = "the `BackgroundLogger`" if bg["median_ns"] < th["median_ns"] else "the output thread (`Logger::compress_on_thread`)"
            w(f"In this bench (one process, warm, the runs back to back) {faster} is the faster of the two into a file ({fmt_time(min(bg['median_ns'], th['median_ns']))} against {fmt_time(max(bg['median_ns'], th['median_ns']))}; which one moves with the shared host's load from run to run of this bench); through the CLI (a fresh process each run, the file replaced each time, as `scripts/cli_logging_cost.py` runs it) the output thread was the faster in alternating runs of one build with either path, by about a tenth of the unlogged run (the measurements are in the message of the commit that made the switch). Both paths are measured here; the figure that counts for the CLI is `scripts/cli_logging_cost.py`'s. With the output on its thread, the loop's thread compresses a chunk itself once three wait to be written, and the last one at the finish once one waits (`PACK_WHEN_PENDING` in `crates/bsmc-log/src/writer/chunk.rs`).")
        w("")
        w("Each in the default protobuf encoding; `/json` in the JSON one (`--log-encoding json`). Chunks of 64 KiB (the default: this writer pays little per chunk, and with the output on its thread smaller chunks are less memory in flight, see `DEFAULT_CHUNK_SIZE_BYTES`). The logger encodes 50,000 messages; most of its time is the MCAP writer's and zstd's (compare `simulate+log/none`).")
        w("")
        enq = crit.get("log_step/enqueue")
        inline = crit.get("log_step/inline-protobuf")
        if enq:
            w(f"**What the control thread pays per step** (`log_step/enqueue`): queuing one step's five records into a `BackgroundLogger` takes a median of **{fmt_time(enq['median_ns'])}** (95 % CI [{fmt_time(enq['lo_ns'])}, {fmt_time(enq['hi_ns'])}]); the issue's bound is 1 us. It allocates nothing in steady state (`crates/bsmc-log/tests/enqueue_allocation_free.rs`, a counting global allocator over 2038 steps, with and without wall-clock publish times)."
              + (f" Logged on the loop's own thread by a `Logger` (protobuf encoding and the MCAP writer, no compression) the same step takes {fmt_time(inline['median_ns'])} (`log_step/inline-protobuf`)." if inline else ""))
            w("")
    size = load(os.path.join(d, "log-size.json"))
    if size:
        pb, js = size["protobuf-zstd"], size["json-zstd"]
        pbn, jsn = size["protobuf-none"], size["json-none"]
        z19 = size.get("protobuf-none-zstd19")
        w("### Log size (`scripts/bench.sh`: `bsmc run -s paper-sim --mcap`, 20 s)")
        w("")
        w(f"zstd (the default): **{pb / 1e6:.2f} MB** in protobuf (the default) against {js / 1e6:.2f} MB in JSON: **{pb / js:.2f}x**; uncompressed {pbn / 1e6:.2f} MB against {jsn / 1e6:.2f} MB ({pbn / jsn:.2f}x)"
          + (f"; the whole uncompressed protobuf file through `zstd -19` is {z19 / 1e6:.2f} MB ({z19 / js:.2f}x)" if z19 else "")
          + ". Before this encoding (64 KiB chunks of JSON) the same log was 3.7 MB. Protobuf's gain is in the writer's time (above) and the uncompressed size.")
        w("")
        fl = load(os.path.join(d, "log-size-bound.json"))
        if fl and "values_zstd" in fl:
            z = {(e["layout"], e["level"]): e for e in fl["values_zstd"]}
            # older JSON: the level its values_zstd were measured at
            level = fl.get("writer_zstd_level", next((e["level"] for e in fl["values_zstd"] if e["level"] != 19), -1))
            chunk_kib = fl.get("writer_chunk_bytes", 256 * 1024) // 1024
            w(f"**The issue's bound, at most half of 3.7 MB ({fl['issue_bound_bytes'] / 1e6:.2f} MB), is out of reach for a lossless log** (one whose messages equal the `--csv` columns, acceptance 1). `scripts/log_size_bound.py` measures it from the same run. The doubles alone take these sizes in zstd, the codec MCAP chunks use (lz4, the other one, is weaker). That is {fl['doubles']:,} values ({fl['columns']} a step), with no index, message header, field tag or time stamp, each layout as one stream (at least as compressible as the writer's {chunk_kib} KiB chunks):")
            w("")
            w(f"| the doubles alone, as | zstd level {level} (the writer's) | zstd level 19 |")
            w("| --- | ---: | ---: |")
            for layout, what in (("rows", "rows (a step's values together, as messages hold them)"), ("columns", "columns (a field's values together)")):
                lo, hi = z.get((layout, level)), z.get((layout, 19))
                if lo and hi:
                    w(f"| {what} | {lo['bytes'] / 1e6:.2f} MB ({lo['secs'] * 1e3:.0f} ms) | {hi['bytes'] / 1e6:.2f} MB ({hi['secs'] * 1e3:.0f} ms) |")
            w("")
            w(f"Only columns at level 19 come in under the bound. But a message is a row: one a step, so that Foxglove plots it against time. And level 19 compresses many times slower than the writer's level {level} (the times above, single-threaded, in Python's zstd).")
            w("")
            w(f"Outside MCAP's codecs, the best column layout tried takes {fl['values_best_bytes'] / 1e6:.2f} MB ({fl['values_best_layout']}). The layouts tried were XOR with the previous value or with a linear prediction, with and without byte planes. (Exact copies and constant fields cost next to nothing in these codecs; recomputing the fields derived from others, such as `w1 = y - y_d`, would save those columns, w1 being one of the 34.) Any log Foxglove can seek in also needs its message indexes on top: {fl['message_index_bytes'] / 1e6:.2f} MB ({fl['messages']:,} messages, 16 bytes each, uncompressed). Foxglove's indexed reader (`@mcap/core`'s `ChunkCursor`) refuses a chunk that holds messages but no message indexes; a file without chunk indexes opens too, but is read whole, as a stream. Even that codec, with the indexes, comes to {fl['floor_bytes'] / 1e6:.2f} MB ({fl['floor_over_bound']:.2f}x the bound). The default log's chunks take {fl['chunk_bytes'] / 1e6:.2f} MB.")
            w("")
            w(f"Writing every value as a 32-bit float (lossy, so no longer equal to the CSV) would bring the five channels to only about {fl['f32_estimate_bytes'] / 1e6:.2f} MB, still {fl['f32_estimate_bytes'] / fl['issue_bound_bytes']:.2f}x the bound. That is an estimate: the messages re-encoded in the writer's chunks.")
            w("")
    rt = load(os.path.join(d, "reproduce-time.json"))
    if rt:
        cores = os.cpu_count() or 1
        busy = (rt["user_secs"] + rt["sys_secs"]) / rt["wall_secs"] if rt["wall_secs"] > 0 else 0.0
        w("### `bsmc reproduce`")
        w("")
        res = load(os.path.join(d, "reproduce", "results.json")) or {}
        entries = res.get("entries", [])
        studies = {}
        for e in entries:
            studies[e.get("study")] = studies.get(e.get("study"), 0) + 1
        order_n = studies.get("order-n", 0)
        encoder = studies.get("encoder", 0)
        link = len(entries) - order_n - encoder
        logs_dir = os.path.join(d, "reproduce", "logs")
        logs = len(os.listdir(logs_dir)) if os.path.isdir(logs_dir) else 0
        w(f"{len(entries)} runs ({link} of the paper's link, {order_n} of the order-n plants with three sensors, "
          f"two forms and the Kalman gains, {encoder} of the encoder study), figures and {logs} MCAP logs: "
          f"{rt['wall_secs']:.2f} s wall clock, {rt['user_secs']:.2f} s user + {rt['sys_secs']:.2f} s system CPU: "
          f"{busy:.2f} of the {cores} cores busy on average, so it is bound by the cores (rayon), not by I/O, "
          f"when that figure is near {cores}. Issue 15's bound, under 20 s, was set for its 168 runs (11.05 s on "
          f"2026-12-18); issue 29's sensor, form, Kalman and encoder runs make up the rest.")
        w("")

    order_n_section(w, crit, cg, m4, m4d)

    # callgrind
    if cg:
        w("## Instructions per controller step on x86-64 (valgrind/callgrind)")
        w("")
        w(
            f"`{cg['command']}`: instructions retired inside `run_steps` (`--toggle-collect`) for "
            f"N1 = {cg['n1']} and N2 = {cg['n2']} steps from a fresh controller, per step = "
            f"(I(N2) - I(N1)) / (N2 - N1): start-up, set-up and the first N1 steps cancel. The input is "
            "`benches/common/trajectory.rs` (the `paper-sim` reference, a measurement lagging it by 4 ms), "
            "the same on the Cortex-M4F. Includes the glibc `libm` calls and "
            f"about {loop_overhead(cg):.0f} instructions of loop and input generation per step (the `run_steps` row below). "
            + ("Deterministic: a repeated N1 run gave the same count to the instruction." if cg.get("deterministic") else "**A repeated run differed.**")
        )
        w("")
        w("| preset | f64 | f32 |")
        w("| --- | ---: | ---: |")
        for p in ["bc", "bsc", "bsdc", "bdfc", "bsdfc"]:
            a = cg["runs"].get(f"{p}/f64")
            b = cg["runs"].get(f"{p}/f32")
            w(f"| {p} | {a['per_step']:,.1f} | {b['per_step']:,.1f} |" if a and b else f"| {p} | - | - |")
        w("")
        for key in ["bsdfc/f64", "bsdfc/f32"]:
            prof = cg.get("profiles", {}).get(key)
            if not prof:
                continue
            w(
                f"Where a BSDFC step ({key.split('/')[1]}) spends its instructions: self cost per step by source "
                "file and function (code inlined into `BacksteppingSmc::step` is listed under the file it came from):"
            )
            w("")
            w("| instructions / step | function |")
            w("| ---: | --- |")
            for cost, fn in prof:
                w(f"| {cost:,.1f} | `{fn}` |")
            w("")

    # M4
    if m4:
        w("## Cortex-M4F (thumbv7em-none-eabihf, f32), emulated")
        w("")
        w(
            f"`{meta.get('m4_command', 'scripts/m4-count.sh')}`: `embedded/m4-harness` (no_std, cortex-m-rt, semihosting) "
            f"under `{meta.get('qemu_cmd', 'qemu-system-arm')}`. With `-icount shift=0` the virtual clock advances 1 ns per "
            "executed instruction and SysTick (processor clock, 25 MHz on this board) counts it: "
            f"{m4['instr_per_tick']:.3f} instructions per tick, measured with a 2-instruction spin loop of two lengths. "
            "Per step = difference of two runs (N1, N2 steps from a fresh controller), so set-up and timer reads cancel; "
            f"resolution about {m4['steps']['bsdfc']['resolution']:.2f} instructions. "
            + ("Deterministic: two QEMU runs printed identical counts." if meta.get("m4_deterministic") else "**Two QEMU runs differed.**")
            + (f" This section was measured again on {meta['m4_git']} ({meta.get('m4_date', '?')}), the rest of this file on {meta.get('git', '?')}."
               if meta.get("m4_git") else "")
        )
        w("")
        w("Instructions are not cycles: on a real M4F most FPU and ALU instructions take 1 cycle, loads and taken branches 2-3, `vdiv`/`vsqrt` 14, so cycles are somewhat higher; at 168 MHz a 2 ms period is 336,000 cycles.")
        w("")
        w(
            "| preset | f32 instructions / step (mean) | share of 336,000 | f32 single step, min - max | "
            "f64 (software double) instructions / step |"
        )
        w("| --- | ---: | ---: | ---: | ---: |")
        for p in ["bc", "bsc", "bsdc", "bdfc", "bsdfc"]:
            s = m4["steps"][p]["instr_per_step"]
            dd = m4d["steps"][p]["instr_per_step"] if m4d else float("nan")
            e = m4.get("extremes", {}).get(p)
            ex = f"{e['min_instr']:,.0f} - {e['max_instr']:,.0f}" if e else "-"
            w(f"| {p} | {s:,.1f} | {100 * s / 336000:.2f} % | {ex} | {dd:,.0f} |")
        w("")
        e = m4.get("extremes", {}).get("bsdfc")
        if e:
            w(
                f"Single steps: each of the first {e['n']:,} steps timed on its own (one SysTick tick = "
                f"{m4['instr_per_tick']:.0f} instructions, so each figure is +-{m4['instr_per_tick']:.0f}, and includes "
                "the call and the two timer reads, a few tens of instructions). The spread comes from the "
                f"data-dependent branches of the law and of `libm`; the longest BSDFC step was step {e['max_at_step']}."
            )
            w("")
        base = [c for c in ("pid-n2", "ladrc-n2", "ladrc-n4") if c in m4["steps"]]
        if base:
            w(
                "The baselines (issue #31: `bsmc_core::Pid` and `Ladrc` as `embedded/m4-harness` configures them, "
                "the paper's link with `b0 = K_u / J`, 2 ms, 12 V), on the same trajectory (`-n2`: order 2, "
                "`ladrc-n4`: order 4, an ESO of 5 states). Each figure includes the harness's loop and sample "
                "generation, the same for every row of this section:"
            )
            w("")
            w("| baseline | f32 instructions / step | f32 stack (bytes) | f64 (software double) instructions / step |")
            w("| --- | ---: | ---: | ---: |")
            for c in base:
                s = m4["steps"][c]["instr_per_step"]
                dd = m4d["steps"][c]["instr_per_step"] if m4d and c in m4d["steps"] else float("nan")
                st = m4.get("stack_by_case", {}).get(c, "-")
                w(f"| {c} | {s:,.1f} | {st} | {dd:,.0f} |")
            w("")
        so = m4["size_of"]
        w("Memory and code (f32 build, `opt-level = 3`, fat LTO):")
        w("")
        w(f"* `size_of::<BacksteppingSmc<f32, 7>>()` = {so['controller']} bytes (of which the estimator state `ControllerState` {so['state']} bytes, the configuration {so['config']} bytes); f64: {m4d['size_of']['controller'] if m4d else '?'} bytes.")
        w(f"* Stack used by one `step` (stack painting below the caller): {m4['stack_bytes']} bytes.")
        if elf32:
            w(f"* Code reachable from the step loop (`run_steps`, the step inlined into it, and every routine it calls): {elf32['step_code_bytes']:,} bytes:")
            w("")
            w("  | bytes | symbol |")
            w("  | ---: | --- |")
            for size, name in elf32["step_code"][:12]:
                w(f"  | {size:,} | `{name}` |")
            w("")
        sz = meta.get("m4_size")
        if sz:
            w(f"* Whole harness binary (`llvm-size`): text {sz['text']:,} B, data {sz['data']:,} B, bss {sz['bss']:,} B (includes cortex-m-rt, semihosting, formatting and the controller's set-up and validation).")
        if elf32 is not None:
            if elf32["soft_double_symbols"]:
                w(f"* **Software double precision linked**: {', '.join(elf32['soft_double_symbols'])}; called from {elf32['soft_double_callers']}.")
            else:
                w("* No software double-precision routine (`__aeabi_d*`, `__*df3`, f32<->f64 conversions) is linked into the f32 binary; the script fails if one is.")
        w("")

    loop = cg.get("closed_loop") if cg else None
    if loop:
        t = loop["total"]
        w("## What bounds the closed loop")
        w("")
        w(
            f"`valgrind --tool=callgrind target/release/examples/closed_loop_run` (one 20 s `paper-sim` BSDFC run, "
            f"whole program): {t / 1e6:,.1f} M instructions, of which the plant (`Plant::advance`) "
            f"{loop['plant'] / 1e6:,.1f} M ({100 * loop['plant'] / t:.0f} %), the controller "
            f"{loop['controller'] / 1e6:,.1f} M ({100 * loop['controller'] / t:.0f} %); {loop['libm'] / 1e6:,.1f} M "
            f"({100 * loop['libm'] / t:.0f} %) of all of them are in the C maths library."
        )
        w("")
        w("| instructions (M) | function (self cost) |")
        w("| ---: | --- |")
        for c, f in loop["top"]:
            w(f"| {c / 1e6:,.1f} | `{f}` |")
        w("")
        cl = crit.get("closed_loop/paper-sim/bsdfc")
        pp = crit.get("plant_period/paper-sim/adaptive")
        pr = crit.get("plant_period/paper-sim/rk4")
        cs = crit.get("controller_step/f64/bsdfc")
        calls = loop.get("plant_calls", {})
        splits = loop.get("splits")
        if cl and pp and cs:
            plant = pp["median_ns"] * 10_000 / 1e6
            ctl = cs["median_ns"] * 10_000 / 1e6
            total = cl["median_ns"] / 1e6
            w(
                f"Wall clock: of the loop's {total:.1f} ms, the plant takes about {plant:.1f} ms "
                f"(`plant_period/paper-sim/adaptive` x 10,000: the recorded periods cycled, so its carried step "
                f"is not quite a run's), the controller {ctl:.1f} ms (`controller_step/f64/bsdfc` x 10,000) and "
                f"the runner's own work (reference, disturbances, metrics) the remaining "
                f"{max(total - plant - ctl, 0):.1f} ms. The adaptive integrator (Dormand–Prince 5(4), issue 34) "
                f"takes about 16,000 steps of six evaluations of the link's right-hand side in the run"
                + (f" ({splits:,} rejected)" if splits is not None else "")
                + f", against the 800,000 evaluations of 10,000 periods x 20 sub-steps x 4 RK4 stages"
                + (f" (`plant_period/paper-sim/rk4`: {fmt_time(pr['median_ns'])} a period, "
                   f"{pr['median_ns'] / 80:.1f} ns an evaluation)" if pr else "")
                + "."
            )
            w("")
        w(
            "A stage's time is the latency of one serial chain, not its instruction count: the stages of "
            "a step depend on each other (a stage's `v` is formed from the previous stage's `v'`), and inside a "
            "stage `v'` depends on `v` through the Stribeck curve `g = F_c + (F_s - F_c) exp(-(v/v_s)^2)`, a "
            "division by `g` (or by the transition's width `g - sigma0 z_ba`) and, in the elasto-plastic transition "
            "zone, a `sin`. The plant kernel (`bsmc-sim/src/plant.rs`) shortens that chain; each step is tested "
            "against the reference right-hand side `Plant::derivatives` (to a few ulp of the largest term) and a "
            "plain RK4 on it (to 1e-12 rad over 4 s): constants folded per period (`K_u u/J`, `sigma_i/J`, "
            "`1/v_s`), so a stage has one division on the chain instead of five; `cos q` for gravity from one "
            "`sin_cos` per period and the angle-addition formula; no `exp` where it cannot change `g`; `exp` and "
            "`sin` as inline polynomials (table-driven `2^(-y/64)`, degree-17 odd `sin` on [-pi/2, pi/2]) instead "
            "of calls into the C library; the transition's argument written in `exp(-(v/v_s)^2)` directly; the "
            "next stage's `v` formed with one multiply-add after the last transcendental; `f64::mul_add` "
            "throughout, with a copy of `Plant::advance` compiled with FMA instructions chosen at run time on x86 "
            "(the portable copy calls the C library's `fma` and gives the same bits on glibc; unit test). The "
            "figures here are the FMA copy; a CPU without FMA runs the portable copy, which is slower."
            + (f" The plant's remaining calls into the C maths library in the callgrind run: "
               + ", ".join(f"`{k}` {n:,}" for k, n in sorted(calls.items()))
               + "." if calls else " The plant made no calls into the C maths library in the callgrind run.")
        )
        w("")
        if cl is not None and cl["median_ns"] > 20e6:
            w(
                "The 20 ms target is missed on this run. The chain that remains is the polynomial `exp`, the "
                "division and the polynomial `sin`; a cheaper integration (larger sub-steps with an exponential "
                "bristle update) would change the integration MODEL.md prescribes (RK4, 0.1 ms) and needs its own "
                "validation. For sweeps, runs are independent and scale with the cores (`bsmc reproduce`, rayon)."
            )
            w("")

    # what bounds the step
    w("## What bounds a step")
    w("")
    if cg:
        for key in ["bsdfc/f64", "bsdfc/f32"]:
            prof, run = cg.get("profiles", {}).get(key), cg["runs"].get(key)
            if prof and run:
                lib = sum(c for c, f in prof if is_libm(f))
                w(
                    f"* Host {key.split('/')[1]}: {lib:,.0f} of {run['per_step']:,.0f} instructions per step "
                    f"({100 * lib / run['per_step']:.0f} %) are in the C maths library (glibc `libm`); the rest is the "
                    "law's arithmetic, inlined into `BacksteppingSmc::step`."
                )
    w(
        "* Per step the law makes 32 calls of transcendental functions: the channel-2 FWNN's 10 wavelets "
        "(`exp` and `cos` each), 4 bells and 2 sigmoids (`exp`), the friction observer's Stribeck curve "
        "and exact `z_hat` update (`exp` x 3, `exp_m1`; the curve is evaluated at the same velocity by "
        "`force`, `adapt` and `advance_z`), and 2 `tanh`. With the paper's FWNN (`a = 1`) every membership "
        "is about 1 over the working range, but the network is evaluated in full."
    )
    w(
        "* The friction observer is the largest optional part: compare `bdfc`/`bsdfc` with `bc`/`bsc`/`bsdc` above."
    )
    w(
        "* Cortex-M4F: `libm`'s `expf`/`expm1f` run in single precision; `sin`/`cos` for `f32` come from "
        "`bsmc-core`'s own single-precision routine (`crates/bsmc-core/src/sincos_f32.rs`), because "
        "`libm::sincosf` works in `f64`, i.e. in software on this core. `libm`'s `sqrtf` is its generic "
        "integer routine on this target (no `vsqrt.f32`); the step calls it once, in the FWNN projection."
    )
    w("")
    w("Further levers for the step, not taken (its targets are met, and each changes a public signature or the rounding of a result):")
    w("")
    w(
        "* Evaluate the Stribeck curve `h(v_hat)` once per step and pass it to `force`, `adapt` and "
        "`advance_z` (one or two `exp` fewer)."
    )
    w(
        "* In `FwnnWeights::project`, compare `||theta||^2` with `M_theta^2` and take the square root only "
        "when projecting (no `sqrt` in the usual step)."
    )
    w(
        "* For `f64` on the host, a polynomial `cos`/`exp` for the FWNN's small arguments (every `z` is "
        "tiny with `a = 1`) would halve the libm share, at the cost of `f64` results no longer matching "
        "the platform's `libm` to the last bit."
    )
    w("")
    print("\n".join(out))
