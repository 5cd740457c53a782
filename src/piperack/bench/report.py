"""The figures of the benchmark suite and docs/PERFORMANCE.md, generated from the suite's JSON.

:data:`FIGURES` is the table of performance targets: each figure names the benchmark it reads, the reference
measured in the same run and the target; :func:`figure_rows` evaluates them on a suite result (a
figure whose benchmark did not run says so), :func:`text_table` prints them and :func:`performance_md`
writes the whole document (targets, scaling, physics trade-off, system breakdown, profiles, and for
every missed target where the time goes and what would close the gap).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

Result = dict[str, Any]
SCHEMA = 1
REGENERATE = ('piperack bench --out bench/results/full.json --doc docs/PERFORMANCE.md   # full run\n'
              'piperack bench --from-json bench/results/full.json --doc docs/PERFORMANCE.md   # doc only')


@dataclass(frozen=True)
class Row:
    ours: str
    reference: str
    ratio: float | None
    met: bool | None


@dataclass(frozen=True)
class Figure:
    key: str
    label: str
    benchmark: str
    reference: str
    target: str
    evaluate: Callable[[Result], Row]
    gap: str = ''          # where the time goes / what would close the gap, shown when missed


def _ms(x: float | None, digits: int = 3) -> str:
    return '-' if x is None else f'{x:.{digits}f} ms'


def _mpc_step(r: Result) -> Row:
    f = r['forms']['urdf']
    lin, box = f['linear_mpc'], f['box_only_qp']
    return Row(f'{_ms(lin["median_ms"])} (p99 {_ms(lin["p99_ms"])})',
               f'box-only QP {_ms(box["median_ms"])} (p99 {_ms(box["p99_ms"])})',
               f['linear_over_box_qp_median'], lin['median_ms'] <= 0.15)


def _mpc_nmpc(r: Result) -> Row:
    f = r['forms']['urdf']
    return Row(_ms(f['linear_mpc']['median_ms']), f'NMPC {_ms(f["nmpc"]["median_ms"], 2)}',
               f['nmpc_over_linear_median'], f['nmpc_over_linear_median'] >= 50.0)


def _controller(r: Result) -> Row:
    s, ref = r['controller_step'], r['pinocchio_rnea_crba_jacobians']
    return Row(f'{_ms(s["median_us"] / 1e3)} (p99 {_ms(s["p99_us"] / 1e3)}), {r["arm_joints"]} joints',
               f'Pinocchio floor {_ms(ref["median_us"] / 1e3, 4)}', r['ratio_median'],
               s['median_us'] <= 250.0)


def _plant(r: Result) -> Row:
    return Row(f'{_ms(r["plant_period"]["median_us"] / 1e3)} per 10 ms', f'bare steps '
               f'{_ms(r["bare_period"]["median_us"] / 1e3)}', r['ratio_median'], r['ratio_median'] <= 1.5)


def _lockstep_ratio(r: Result) -> Row:
    p, i = r['lockstep']['processes'], r['lockstep']['inprocess']
    ratio = r['lockstep']['processes_over_inprocess']
    return Row(f'RTF {p["real_time_factor"]:.2f}' if p.get('real_time_factor') else f'error: {p.get("error")}',
               f'in-process RTF {i["real_time_factor"]:.2f}', ratio, None if ratio is None else ratio >= 0.6)


def _lockstep_rtf(r: Result) -> Row:
    p = r['lockstep']['processes']
    rtf = p.get('real_time_factor')
    return Row('-' if rtf is None else f'RTF {rtf:.2f} over {r["lockstep"]["duration_s"]:g} s', '-', None,
               None if rtf is None else rtf >= 2.0)


def _latency(r: Result) -> Row:
    """The plant's own command wait when the plant reports it, else the outside observer's."""
    rt = r['realtime']
    seen = rt['cycle_latency_ms']
    observer = f'observer: p99 {_ms(seen["p99"], 2)}, median {_ms(seen["median"], 2)}'
    plant = rt.get('plant_command_wait_ms') or {}
    if plant.get('p99') is not None:
        return Row(f'p99 {_ms(plant["p99"], 2)} (median {_ms(plant["median"], 2)}), plant\'s view', observer,
                   None, plant['p99'] <= 2.0)
    return Row(observer, '-', None, None if seen['p99'] is None else seen['p99'] <= 2.0)


def _deadlines(r: Result) -> Row:
    rt = r['realtime']
    misses = rt.get('deadline_misses')
    return Row(f'{misses} of {rt.get("steps")} periods in {rt["duration_s"]:g} s', '-', None,
               None if misses is None else misses == 0)


def _bridge_latency(r: Result) -> Row:
    b, d = r['bridged']['latency_ms'], r['direct']['latency_ms']
    added = b['p99'] - d['p99']
    return Row(f'p99 {_ms(b["p99"], 2)} (+{added:.2f} ms)', f'direct zenoh p99 {_ms(d["p99"], 2)}',
               r['latency_ratio_bridged_over_direct']['p99'], added <= 0.5)


def _bridge_loss(r: Result) -> Row:
    b = r['bridged']
    return Row(f'{b["lost"]} lost of {b["published"]} at {r["rate_hz"]:g} Hz', f'direct: {r["direct"]["lost"]} lost',
               None, b['lost'] == 0)


def _recorder_ratio(r: Result) -> Row:
    ours, ref = r.get('node_sustained_msgs_per_s'), r['rosbags_writer_msgs_per_s']
    ratio = r.get('node_vs_rosbags_writer')
    return Row('-' if ours is None else f'{ours:.0f} msg/s', f'rosbags Writer {ref:.0f} msg/s', ratio,
               None if ratio is None else ratio >= 0.8)


def _recorder_rate(r: Result) -> Row:
    ours = r.get('node_sustained_msgs_per_s')
    return Row('-' if ours is None else f'{ours:.0f} msg/s sustained, 0 lost', '-', None,
               None if ours is None else ours >= 5000.0)


def _model(r: Result) -> Row:
    return Row(f'{_ms(r["model_step"]["median_us"] / 1e3, 4)}',
               f'Pinocchio raw {_ms(r["pinocchio_raw"]["median_us"] / 1e3, 4)}',
               r['ratio_median'], None)


FIGURES: tuple[Figure, ...] = (
    Figure('mpc_step', 'MPC step (update + solve, full constraint set)', 'mpc', 'box-only OSQP QP, same size',
           'median <= 0.15 ms', _mpc_step,
           'In the Case-1 benchmark the step is about 3x the box-only QP of the same size (OSQP\'s floor); '
           'the rest is the in-place update of A, l, u (see the MPC profile). In Case 2 the step is far '
           'slower (MPC median in the system section): the arm moves, so the terminal ingredients (a DARE, '
           'scipy.linalg.solve_discrete_are, and an OSQP update of P that refactorises the KKT system) are '
           'recomputed at every step, and under the theta noise OSQP needs ~10x the iterations of the '
           'noise-free run. Closing it: refresh the terminal ingredients only when alpha, beta move by more '
           'than ~1 % (or on a slower clock), and tune OSQP for the noisy case (adaptive rho, eps).'),
    Figure('mpc_nmpc', 'MPC speed-up over the NMPC', 'mpc', 'NMPC (CasADi/IPOPT), same problem',
           '>= 50x faster', _mpc_nmpc,
           'The reference is what it is: IPOPT on a 10-step problem needs a few ms here; the ratio grows only '
           'if our step shrinks (see the MPC step row).'),
    Figure('controller', 'arm controller step, 21 joints', 'controller', 'Pinocchio RNEA+CRBA+Jacobians',
           'median <= 0.25 ms', _controller,
           'Python-level work per step, not the dynamics (the Pinocchio floor is ~1 % of it). Already done: '
           'the avoidance rows batched (one Gram matrix for every pair, point Jacobians of the active rows '
           'only), LAPACK called directly for B^-1 and the task inverses, a scalar path for the one-row '
           'task (2.3x faster than before, same torques to 1e-13). What is left is a fixed cost of about '
           '250 numpy/Pinocchio calls of ~1 us each (a 9-joint arm costs 0.32 ms too, scaling section): '
           'avoidance geometry ~25 %, arm_moment (four forward kinematics passes) ~10 %, the step\'s own '
           'Pinocchio calls ~20 % (profile below). Closing it needs the step in compiled code (a C++ '
           'extension or a JIT), which the project\'s dependencies do not include.'),
    Figure('plant', 'plant control period (10 physics steps + sensing)', 'plant', 'bare stepSimulation x 10',
           '<= 1.5x the bare steps', _plant),
    Figure('lockstep_ratio', 'whole Case 2 in lockstep, all nodes as processes', 'system',
           'the same loop in one process, no ROS', '>= 60 % of in-process speed', _lockstep_ratio,
           'Per period the processes add two DDS hops (state -> controllers, commands -> plant), the '
           'serialisation of ~10 messages and one rclpy callback per message to the same computation; '
           'the plant\'s own view of it (command wait vs physics step, per period) is in the system '
           'section. On 2 shared cores the three busy processes also compete. Tried: rclpy\'s experimental '
           'EventsExecutor (Jazzy) in the nodes: the run stalls at the plant\'s start handshake (sim time '
           'never starts), also with the executor in the two controllers only. Closing it: fewer callbacks '
           'per step (one synchronised state message instead of three), and no /plant/truth clearance '
           'computation in the plant\'s critical path.'),
    Figure('lockstep_rtf', 'Case 2 real-time factor (processes, default physics settings)', 'system', '-',
           'RTF >= 2', _lockstep_rtf,
           'The in-process loop is the ceiling of the processes: its parts (system section) add up to '
           'the wall time per 10 ms period shown there, so RTF >= 2 needs that sum below 5 ms. The '
           'physics trade-off below gives the cheapest accurate plant setting (the plant step is the '
           'largest part); the arm controller and the MPC in Case 2 are the next ones.'),
    Figure('latency', 'cycle latency, realtime (state published -> commands in)', 'system', 'outside observer',
           'p99 <= 2 ms', _latency,
           'The latency is the controllers\' compute (MPC and arm controller in parallel, each in its own '
           'process) plus two DDS hops; its p99 follows the arm controller\'s and the MPC\'s p99.'),
    Figure('deadlines', 'deadline misses, realtime at 100 Hz', 'system', '-', '0 over 60 s', _deadlines,
           'A period is missed when plant step + the slower controller exceed 10 ms: see the lockstep '
           'real-time factor (below 1 there means misses here).'),
    Figure('bridge_latency', 'Zenoh bridge latency', 'bridge', 'direct zenoh put/sub, same bytes',
           'adds <= 0.5 ms p99', _bridge_latency,
           'Not profiled here. The bridged path adds a DDS hop and an rclpy subscription callback per '
           'message (deserialise in Python, re-encode, zenoh put) to what the direct path does; at 1 kHz '
           'the p99 is set by the callback\'s scheduling on 2 shared cores (the bridge\'s median is '
           'close to the direct one).'),
    Figure('bridge_loss', 'Zenoh bridge, 1 kHz JointState', 'bridge', '-', '0 lost', _bridge_loss),
    Figure('recorder_ratio', 'recorder node sustained rate', 'recorder', 'rosbags Writer in-process',
           '>= 80 % of it', _recorder_ratio,
           'The reference writes in-process without DDS; the node receives every message through rclpy '
           '(deserialisation, one Python callback each): the rclpy executor is the cost.'),
    Figure('recorder_rate', 'recorder node rate', 'recorder', '-', '>= 5 000 msg/s', _recorder_rate),
    Figure('model', 'robot model call (FK + Jacobian + B + h + CoM), 21 joints', 'model',
           'Pinocchio raw calls', '- (context)', _model),
)


def figure_rows(suite: Result) -> list[dict[str, Any]]:
    """Every figure of :data:`FIGURES` on a suite result: one dict per figure, always."""
    out = []
    for f in FIGURES:
        row: dict[str, Any] = {'key': f.key, 'figure': f.label, 'benchmark': f.benchmark, 'target': f.target}
        result = suite.get('results', {}).get(f.benchmark)
        if result is None:
            error = suite.get('errors', {}).get(f.benchmark)
            row.update(ours='not run' if error is None else f'failed: {error}', reference=f.reference,
                       ratio=None, met=None)
        else:
            try:
                r = f.evaluate(result)
                row.update(ours=r.ours, reference=r.reference, ratio=r.ratio, met=r.met)
            except (KeyError, TypeError, ZeroDivisionError) as exc:
                row.update(ours=f'incomplete result ({type(exc).__name__}: {exc})', reference=f.reference,
                           ratio=None, met=None)
        out.append(row)
    return out


def _met(met: bool | None) -> str:
    return {True: 'yes', False: 'NO', None: '-'}[met]


def _ratio(x: float | None) -> str:
    return '-' if x is None or not math.isfinite(x) else f'{x:.2f}'


def text_table(rows: list[dict[str, Any]]) -> str:
    cols = ('figure', 'ours', 'reference', 'ratio', 'target', 'met')
    cells = [[r['figure'], r['ours'], r['reference'], _ratio(r['ratio']), r['target'], _met(r['met'])] for r in rows]
    width = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
    line = lambda xs: '  '.join(x.ljust(w) for x, w in zip(xs, width)).rstrip()  # noqa: E731
    return '\n'.join([line(cols), line(['-' * w for w in width])] + [line(c) for c in cells])


def _md_table(header: list[str], rows: list[list[Any]]) -> list[str]:
    out = ['| ' + ' | '.join(header) + ' |', '|' + '|'.join('---' for _ in header) + '|']
    out += ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]
    return out + ['']


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return '-'
    if isinstance(x, bool):
        return 'yes' if x else 'no'
    if isinstance(x, float):
        return f'{x:.{digits}g}'
    return str(x)


def _section(results: Result, name: str, title: str) -> tuple[list[str], dict | None]:
    """A section's heading and benchmark ``name``'s results; the heading says so when it did not run."""
    out, r = [f'## {title}', ''], results.get(name)
    return (out + [f'({name} benchmark not run)', ''], None) if r is None else (out, r)


def _cpu_budget(results: Result) -> list[str]:
    """Per-node CPU per control step (this tree, and a reference tree measured beside it)."""
    out, r = _section(results, 'cpu_budget', 'CPU budget of a control period (Case 2, lockstep, per node)')
    if r is None:
        return out
    trees = r['trees']
    keys = list(trees)
    nodes = sorted({n for t in trees.values() for n in t['cpu_ms_per_step']} - {'total'}) + ['total']
    out += [f'Process CPU (user + system, all threads) per control step [ms], from /proc, start-up removed '
            f'(runs of {r["durations_s"][0]:g} s and {r["durations_s"][1]:g} s of sim time, their difference); '
            'one 10 ms period of two cores is 20 ms.  Columns: ' +
            '; '.join(f'`{k}` = commit {trees[k]["commit"]}' for k in keys) + '.', '']
    ratios = [(f'reference{s} / this{s}', f'this{s}', f'reference{s}') for s in ('', '_observers')
              if f'reference{s}' in trees and f'this{s}' in trees]
    header = ['process'] + [f'{k} [ms/step]' for k in keys] + [r[0] for r in ratios]
    rows = []
    for n in nodes:
        vals = [trees[k]['cpu_ms_per_step'].get(n) for k in keys]
        row = [n] + [_fmt(v) for v in vals]
        for _, this, ref in ratios:
            a, b = trees[this]['cpu_ms_per_step'].get(n), trees[ref]['cpu_ms_per_step'].get(n)
            row.append(_ratio(b / a if a and b else None))
        rows.append(row)
    rows.append(['real-time factor of the long run'] +
                [_fmt(trees[k]['long_run_real_time_factor']) for k in keys] + [''] * len(ratios))
    out += _md_table(header, rows) + ['']
    t = results.get('transport')
    if t is not None:
        out += ['Cost of one message received (JointState of 26 joints, 500 Hz, two processes; '
                '`piperack.bench.transport_bench`):', '']
        out += _md_table(['executor', 'CPU per message [ms]', 'x single-threaded'],
                         [[k, _fmt(v['cpu_ms_per_msg_median']), _ratio(v['ratio_to_single_threaded'])]
                          for k, v in t['kinds'].items()]) + ['']
    return out


def _scaling(results: Result) -> list[str]:
    out, s = _section(results, 'scaling', 'Scaling')
    if s is None:
        return out
    out += ['MPC step vs horizon K (Case-1 closed loop, every Case-2 constraint; the authors used K = 100):', '']
    out += _md_table(['K', 'median [ms]', 'p99 [ms]', 'x K=10', 'solver statuses'],
                     [[r['horizon'], _fmt(r['median_ms']), _fmt(r['p99_ms']), _fmt(r['over_K10']),
                       ', '.join(r['statuses'])] for r in s['mpc_vs_horizon']])
    out += ['Arm controller step vs arm joints (arms generated from config/robot.yaml, n_modules changed):', '']
    out += _md_table(['joints', 'modules', 'median [us]', 'p99 [us]', 'Pinocchio floor [us]', 'ratio'],
                     [[r['arm_joints'], r['modules'], _fmt(r['median_us'], 4), _fmt(r['p99_us'], 4),
                       _fmt(r['pinocchio_floor_median_us']), _fmt(r['ratio_median'])]
                      for r in s['controller_vs_joints']])
    p = results.get('physics')
    if p is not None:
        it = p['default']['solver_iterations']
        rows = [r for r in p['rows'] if r['solver_iterations'] == it] or p['rows']
        out += [f'Lockstep real-time factor vs physics rate (Case 2 in one process, {rows[0]["solver_iterations"]} '
                f'solver iterations, {p["duration_s"]:g} s of sim time):', '']
        out += _md_table(['physics rate [Hz]', 'steps per period', 'RTF', 'plant step median [ms]'],
                         [[_fmt(r['physics_rate_hz']), int(round(r['physics_rate_hz'] * 0.01)),
                           _fmt(r['real_time_factor']), _fmt(r['plant_step_median_ms'])] for r in rows])
    return out


def _physics(results: Result) -> list[str]:
    out, p = _section(results, 'physics', 'Physics settings: the accuracy/speed trade-off')
    if p is None:
        return out
    ref, rec, dft = p['reference'], p['recommended'], p['default']
    out += [f'Case 2 in one process ({p["duration_s"]:g} s of sim time) at every physics rate x solver '
            f'iterations; control period 10 ms. Reference: the most accurate setting '
            f'({_fmt(ref["physics_rate_hz"])} Hz, {ref["solver_iterations"]} iterations). A setting is accepted '
            'when every scenario metric stays within its tolerance of the reference: the stated one, or the '
            'metric\'s change under another measurement-noise seed at the reference setting when that is '
            'larger (the scenario\'s own noise floor):', '']
    floor, applied = p.get('noise_floor', {}), p.get('tolerance_applied', p['tolerances'])
    out += _md_table(['metric', 'stated tolerance', 'noise floor', 'applied'],
                     [[k, _fmt(v), _fmt(floor.get(k), 2), _fmt(applied.get(k), 2)] for k, v in p['tolerances'].items()])
    keys = list(p['tolerances'])
    out += _md_table(['rate [Hz]', 'iterations', 'plant period, round-robin [ms]', 'plant step in the run [ms]',
                      'RTF of the run'] + [f'd {k}' for k in keys] + ['accepted'],
                     [[_fmt(r['physics_rate_hz']), r['solver_iterations'], _fmt(r.get('plant_period_interleaved_ms')),
                       _fmt(r['plant_step_median_ms']), _fmt(r['real_time_factor'])]
                      + [_fmt(r['deviation'][k], 2) for k in keys] + [_fmt(r['within_tolerance'])]
                      for r in p['rows']])
    whole = p.get('whole_scenario')
    label = 'Measured choice' if not whole or whole['accepted'] else 'Best on the grid (rejected below)'
    out += [f'**{label}: {_fmt(rec["physics_rate_hz"])} Hz, {rec["solver_iterations"]} solver iterations** '
            f'(the accepted setting with the cheapest plant period, '
            f'{_fmt(rec.get("plant_period_interleaved_ms") or rec["plant_step_median_ms"])} ms measured round-robin '
            'against all the others, which removes the drift of the machine\'s load between the runs). The plant\'s '
            f'defaults are {_fmt(dft["physics_rate_hz"])} Hz and {dft["solver_iterations"]} iterations '
            '(piperack.sim.params.PlantParams); the figures above are measured at the defaults.', '']
    if whole:
        rows = [[k, _fmt(whole['recommended']['metrics'][k], 3), _fmt(whole['default']['metrics'][k], 3),
                 _fmt(whole['deviation'][k], 2), _fmt(v)] for k, v in whole['tolerances'].items()]
        verdict = ('accepted: the choice holds on every plateau' if whole['accepted'] else
                   f'REJECTED ({", ".join(whole["failed"])} beyond tolerance): the defaults stay')
        out += [f'Whole-scenario check ({_fmt(whole["duration_s"])} s of Case 2, every force plateau): the choice '
                f'against the defaults, {verdict}.', '']
        out += _md_table(['metric', 'choice', 'defaults', 'deviation', 'tolerance'], rows)
    return out


def _system(results: Result) -> list[str]:
    out, s = _section(results, 'system', 'Where the time of one control period goes (Case 2 in one process)')
    if s is None:
        return out
    i = s['lockstep']['inprocess']
    out += [f'Case 2, {s["lockstep"]["duration_s"]:g} s of sim time, default physics settings, real-time factor '
            f'{i["real_time_factor"]:.2f}:', '']
    out += _md_table(['part', 'median per period [ms]', 'share of wall time'],
                     [[k, _fmt(v['median_ms']), f'{100 * v["share_of_wall"]:.0f} %'] for k, v in i['parts'].items()])
    if 'mpc_iterations_median' in i:
        out += [f'In Case 2 the MPC step takes {_fmt(i["mpc_solve_ms"]["median"])} ms median (p99 '
                f'{_fmt(i["mpc_solve_ms"]["p99"])} ms) with {i["mpc_iterations_median"]:.0f} OSQP iterations '
                f'median, the arm controller {_fmt(i["controller_step_ms"]["median"])} ms (p99 '
                f'{_fmt(i["controller_step_ms"]["p99"])} ms).', '']
    metrics = ('theta_ss_error_rad', 'theta_max_abs_rad', 'ee_final_position_error_m', 'ee_tracking_rmse_m',
               'constraint_violations', 'fell', 'steps')
    p = s['lockstep']['processes']
    total = sum(v['median_ms'] for v in i['parts'].values())
    out += [f'Sum of the medians: {total:.2f} ms per 10 ms period.', '']
    wait, step = p.get('command_wait_ms') or {}, p.get('plant_step_ms') or {}
    if wait.get('median') is not None and step.get('median') is not None:
        out += [f'The same scenario as processes, the plant\'s view per period: it waits '
                f'{wait["median"]:.2f} ms median (p99 {wait["p99"]:.2f} ms) from publishing the state to '
                f'having both commands and steps the physics in {step["median"]:.2f} ms median; in one '
                f'process MPC + arm controller take '
                f'{i["parts"]["mpc"]["median_ms"] + i["parts"]["arm_controller"]["median_ms"]:.2f} ms.', '']
    out += ['Same scenario, processes vs one process (same effective scenario and seed; the runs differ '
            'only by the transport, so differences here are what the message path changes):', '']
    out += _md_table(['metric', 'processes', 'in-process'],
                     [[k, _fmt(s['lockstep']['processes'].get(k)), _fmt(i.get(k))] for k in metrics])
    return out


def _latency_variants(results: Result) -> list[str]:
    """The realtime latency benchmark (piperack.bench.latency_bench): one row per variant."""
    out, r = _section(results, 'latency',
                      'Realtime latency, cyclictest-style (Case 2 at 100 Hz, recorder and bridge on)')
    if r is None:
        return out
    m = r.get('machine', {})
    out += [f'Measured on {m.get("processor")}, {m.get("cpus")} CPUs, {m.get("system")} (load average '
            f'{_fmt(m.get("load_average_1min"))} after the runs), which need not be the machine of the other '
            'sections when the benchmark was run on its own (`piperack bench latency`).', '']
    out += [f'`piperack bench latency`: the whole Case 2 ({r["duration_s"]:g} s) in realtime mode per variant, one '
            'run each, one after another (the host drifts between them: compare a variant with its neighbours, '
            'not with another day).  Lateness: how late a period\'s state went out against its deadline; slip: '
            'how far sim time fell behind wall time (a late period moves the schedule on, '
            '`run.realtime.manage_overruns`; "-": a run from before, whose schedule stayed anchored, so a '
            'run that fell behind stayed late); wait: state published -> '
            'both commands in.  Lost: samples the bag lost (the recorder\'s own counts) / truth steps missing '
            'from the launcher\'s record, against the periods the plant stepped.  docs/SYSTEM.md, '
            '"Real-time scheduling".', '']
    rows = []
    for name, v in r['variants'].items():
        if 'error' in v:
            rows.append([name, v['error'][:80]] + [''] * 8)
            continue
        late, wait = v['period_late_ms'], v['command_wait_ms']
        rmse = v.get('force_rmse_N') or {}
        failed = f'; exit {v["exit"]}: {v.get("run_error") or "?"}' if v.get('exit') else ''
        rows.append([name, f'{v["deadline_misses"]} / {v["steps"]} ({100 * v["miss_share"]:.2f} %){failed}',
                     f'{_fmt(late.get("median"))} / {_fmt(late.get("p99"))} / {_fmt(late.get("max"))}',
                     _fmt(v.get('schedule_slip_s')),
                     f'{_fmt(wait.get("median"))} / {_fmt(wait.get("p99"))} / {_fmt(wait.get("max"))}',
                     ' / '.join(_fmt(x, 3) for x in rmse.values()), v.get('constraint_violations'),
                     _fmt(v.get('min_obstacle_distance_m'), 4),
                     f'{v["lost"]["bag"]} / {v["lost"]["record_truth"]}',
                     _fmt((v.get('cpu_ms_per_step') or {}).get('total'))])
    out += _md_table(['variant', 'misses', 'lateness med / p99 / max [ms]', 'slip [s]', 'wait med / p99 / max [ms]',
                      'force RMSE 3 / 6 / 9 N', 'violations', 'min arm-pipe [m]', 'lost (bag / record)',
                      'CPU per period [ms]'], rows)
    return out


def _profiles(results: Result) -> list[str]:
    out, p = _section(results, 'profile', 'Profiles (cProfile: share of the profiled time)')
    if p is None:
        return out
    for name, title in (('controller', 'Arm controller step (21 joints)'), ('mpc', 'MPC closed loop, K = 10'),
                        ('inprocess', 'Case 2 in one process')):
        prof = p[name]
        out += [f'{title}: functions by own time ({prof["total_s"]:.2f} s profiled)', '']
        out += _md_table(['own %', 'cumulative %', 'calls', 'function'],
                         [[f'{100 * r["tottime_share"]:.1f}', f'{100 * r["cumtime_share"]:.1f}', r['calls'],
                           f'`{r["function"]}`'] for r in prof['by_own_time']])
    return out


def _optimisations(results: Result) -> list[str]:
    out = ['## Optimisation made, measured', '']
    rows = (results.get('profile') or {}).get('terminal_refresh')
    if not rows:
        return out + ['(profile benchmark not run)', '']
    out += ['The MPC re-solved its terminal DARE and updated P in OSQP (a KKT refactorisation) whenever '
            'alpha or beta changed by 1e-6 relative, i.e. at every step while the arm moves. Refreshing '
            'only beyond 0.1 % (`piperack.core.mpc.TERMINAL_REFRESH_REL`), Case 2 in one process, '
            f'{rows[0]["duration_s"]:g} s of sim time (two sequential runs on the shared machine: their ratio '
            'also carries the load drift between them; the metrics show the behaviour is unchanged):', '']
    keys = ('mpc_median_ms', 'mpc_p99_ms', 'theta_ss_error_rad', 'theta_max_abs_rad', 'ee_final_position_error_m',
            'constraint_violations', 'mpc_status_nonzero_steps')
    out += _md_table(['refresh above'] + list(keys),
                     [[_fmt(r['terminal_refresh_rel'])] + [_fmt(r[k], 4) for k in keys] for r in rows])
    return out


def performance_md(suite: Result, source: str) -> str:
    """docs/PERFORMANCE.md for a suite result read from ``source`` (its path, as shown in the header)."""
    m = suite['machine']
    rows = figure_rows(suite)
    results = suite.get('results', {})
    out = ['# Performance', '',
           f'<!-- Generated from {source} by `piperack bench`; do not edit by hand. -->',
           f'Generated from `{source}` ({"quick" if suite.get("quick") else "full"} run) by `piperack bench`. '
           'Regenerate with:', '', '```', REGENERATE, '```', '',
           f'Machine: {m.get("processor")} ({m.get("machine")}), {m.get("cpus")} CPUs, '
           f'{m.get("memory_gb", "?")} GB, {m.get("system")}, Python {m.get("python")}; load average '
           f'{_fmt(m.get("load_average_1min"))} at the start.  Shared and noisy (other work ran beside this '
           'run): every figure is measured side by side with its reference in the same run and given as a '
           'ratio; medians and p99 over the repeats; suite time '
           f'{sum(suite.get("elapsed_s", {}).values()) / 60:.1f} min.', '',
           '## Targets', '']
    out += _md_table(['figure', 'ours', 'reference (same run)', 'ratio', 'target', 'met'],
                     [[r['figure'], r['ours'], r['reference'], _ratio(r['ratio']), r['target'], _met(r['met'])]
                      for r in rows])
    missed = [(r, f) for r, f in zip(rows, FIGURES) if r['met'] is False]
    if missed:
        out += ['### Missed targets: where the time goes, what would close the gap', '']
        out += [f'- **{r["figure"]}** ({r["ours"]}; target {r["target"]}): {f.gap or "see the profiles below."}'
                for r, f in missed] + ['']
    out += (_system(results) + _latency_variants(results) + _cpu_budget(results) + _scaling(results) + _physics(results)
            + _optimisations(results) + _profiles(results))
    errors = suite.get('errors', {})
    if errors:
        out += ['## Benchmarks that failed in this run', ''] + [f'- {k}: {v}' for k, v in errors.items()] + ['']
    return '\n'.join(out).rstrip() + '\n'
