"""The paper evaluation's report: markdown tables laid out like the paper's, and PNG plots.

matplotlib's object API (Figure + savefig), never pyplot, as in riskmonitor_ros.plots.
"""
from pathlib import Path

from matplotlib.figure import Figure
import numpy as np

from riskmonitor_ros import metrics

TABLE_METRICS = (('auroc', 'AUROC'), ('ap', 'AP'), ('pr30', 'Pr30'), ('pr50', 'Pr50'),
                 ('pr70', 'Pr70'), ('pr100', 'Pr100'), ('ece', 'ECE'),
                 ('recall_at_fpr5', 'R@5%FA'))
LOWER_IS_BETTER = {'ece'}
SET_TITLES = {'nominal': 'nominal traffic (the nuScenes analogue, imbalanced)',
              'critical': 'safety-critical, balanced (the NeuroNCAP analogue)'}
POLICY_TITLES = {'planner': 'planner alone', 'corridor': 'corridor brake (NeuroNCAP)',
                 'riskmonitor': 'RiskMonitor brake', 'oracle': 'oracle (true label)',
                 'riskmonitor[false_alarm]': 'RiskMonitor brake, false_alarm threshold',
                 'riskmonitor[miss]': 'RiskMonitor brake, miss threshold (conformal)'}


def _pct(value):
    return '–' if value is None else f'{100 * value:.1f}'


def _cell(entry, key, best):
    value = entry.get(key)
    if value is None:
        return '–'
    text = _pct(value)
    ci = entry.get('ci', {}).get(key)
    if ci:
        text += f' <sub>[{_pct(ci[0])}, {_pct(ci[1])}]</sub>'
    return f'**{text}**' if best else text


def open_loop_table(set_results):
    """Return the markdown table of one test set: a row per method, the best in bold."""
    head = '| Method | ' + ' | '.join(t for _, t in TABLE_METRICS) + ' |'
    rows = [head, '|' + '---|' * (len(TABLE_METRICS) + 1)]
    best = {}
    for key, _ in TABLE_METRICS:
        values = {m: r.get(key) for m, r in set_results.items() if r.get(key) is not None}
        if len(set(values.values())) > 1:  # no bold where every method ties
            pick = min if key in LOWER_IS_BETTER else max
            best[key] = pick(values.values())
    for method, entry in set_results.items():
        cells = [_cell(entry, k, entry.get(k) is not None and entry.get(k) == best.get(k))
                 for k, _ in TABLE_METRICS]
        rows.append(f'| {method} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(rows)


def closed_loop_table(closed):
    """Return the collision-rate / NCAP-score table: a row per policy, a column pair per type."""
    types = [t for t in closed if t != 'average'] + (['average'] if 'average' in closed else [])
    policies = list(next(iter(closed.values())).keys()) if closed else []
    head = '| Policy | ' + ' | '.join(f'{t} coll. % | {t} NCAP' for t in types) + ' |'
    rows = [head, '|' + '---|' * (2 * len(types) + 1)]
    for policy in policies:
        cells = []
        for t in types:
            entry = closed[t].get(policy, {})
            score = entry.get('ncap_score')
            cells += [_pct(entry.get('collision_rate')),
                      '–' if score is None else f'{score:.2f}']
        rows.append(f'| {POLICY_TITLES.get(policy, policy)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(rows)


def ablation_table(factor, rows):
    """Return one ablation's table: a row per value, AUROC and AP on both test sets."""
    lines = [f'| {factor} | nominal AUROC | nominal AP | critical AUROC | critical AP |',
             '|---|---|---|---|---|']
    for value, row in rows.items():
        cells = [_pct(row.get(s, {}).get(k)) for s in ('nominal', 'critical')
                 for k in ('auroc', 'ap')]
        lines.append(f'| {value} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def data_table(data):
    """Return the bags' sizes and collision shares."""
    lines = ['| Bag | runs | frames | collision frames |', '|---|---|---|---|']
    order = [f'{split}_{kind}' for split in ('train', 'val', 'test')
             for kind in ('nominal', 'critical')]
    for name in sorted(data, key=lambda n: order.index(n) if n in order else len(order)):
        entry = data[name]
        bag = entry.get('bag', entry)
        lines.append(f'| {name} | {bag["runs"]} | {bag["frames"]:,} | '
                     f'{bag["collision_frames"]:,} ({_pct(bag["collision_frame_share"])} %) |')
    return '\n'.join(lines)


def markdown(results):
    """Return the whole report as markdown."""
    mode = 'quick (CI scale: the figures are not meaningful)' if results['quick'] else 'full'
    parts = ['# RiskMonitor on the benchmark world: the paper\'s evaluation', '',
             f'Produced by `riskmonitor bench paper{" --quick" if results["quick"] else ""}` '
             f'({mode}), seed {results["settings"]["seed"]}, '
             f'{results["timing_s"]["total"] / 60:.1f} min. All figures in per cent; '
             'brackets: 95 % bootstrap interval resampling scenes, then runs within scenes.',
             '', '## Data (disjoint train / val / test scenes)', '', data_table(results['data'])]
    balance = results['data'].get('test_critical', {}).get('balance')
    if balance:
        runs = ', '.join(f'{k} {v}' for k, v in balance['runs'].items())
        parts += ['', f'Critical test set balanced by the integer program: runs per scene '
                      f'{runs} (spread {balance["spread"]}); expected collision-frame share '
                      f'{_pct(balance["collision_share"])} %.']
    for set_name, set_results in results['open_loop'].items():
        parts += ['', f'## Open loop: {SET_TITLES.get(set_name, set_name)}', '',
                  open_loop_table(set_results)]
    extras = results.get('open_loop_extras', {})
    if extras.get('gmm_sigma0') is not None:
        parts += ['', f'GMM sigma0 chosen on validation: {extras["gmm_sigma0"]:.3g} m^2. '
                      'RBD and MC Dropout scores are not probabilities: no ECE.']
    cost = extras.get('cost')
    if cost:
        parts += ['', f'### Cost per frame (ms, one frame of {cost["n_agents"]} agents, this '
                      'machine)', '', '| Method | ms / frame |', '|---|---|']
        parts += [f'| {m} | {v:.2f} |' for m, v in cost['ms_per_frame'].items()]
    parts += ['', '## Ablations (RiskMonitor, one factor at a time)']
    for factor, rows in results['ablations'].items():
        parts += ['', ablation_table(factor, rows)]
    parts += actionable_sections(results.get('actionable'))
    parts += ['', '## Closed loop: critical test scenes', '',
              closed_loop_table(results['closed_loop']), '',
              '## Closed loop: nominal test scenes', '',
              '| Policy | false brakes (% of frames) | mean speed loss (m/s) |', '|---|---|---|']
    for policy, rate in results['false_brake_rate'].items():
        loss = (results.get('speed_loss') or {}).get(policy)
        parts.append(f'| {POLICY_TITLES.get(policy, policy)} | {_pct(rate)} | '
                     f'{"–" if loss is None else f"{loss:.2f}"} |')
    ros = results.get('ros_vs_inprocess', {})
    if ros:
        parts += ['', '## RiskMonitor through ROS vs in-process', '',
                  '| ' + ' | '.join(ros) + ' |', '|' + '---|' * len(ros),
                  '| ' + ' | '.join(str(v) for v in ros.values()) + ' |']
    parts += ['', '## Time per stage (s)', '', '| stage | s |', '|---|---|']
    parts += [f'| {k} | {v} |' for k, v in results['timing_s'].items()]
    return '\n'.join(parts) + '\n'


def pr_curves_plot(scores, eval_set, methods, path):
    """Plot every method's precision-recall curve on one test set."""
    fig = Figure(figsize=(6, 4.5))
    ax = fig.subplots()
    labels = eval_set.frames.labels
    if labels.any():
        for method in methods:
            precision, recall, _ = metrics.pr_curve(labels, scores[eval_set.name, method])
            ax.step(np.r_[0, recall], np.r_[precision[0], precision], where='pre', label=method)
        ax.axhline(labels.mean(), color='#888888', linestyle=':', label='chance')
        ax.legend(fontsize=8)
    else:  # a small run's set can hold no collision frame: say so instead of failing
        ax.text(0.5, 0.5, f'no collision frames in {labels.size} frames:\nno PR curve',
                ha='center', va='center', transform=ax.transAxes)
    ax.set(xlabel='recall', ylabel='precision', xlim=(0, 1), ylim=(0, 1.02),
           title=f'PR curves, {eval_set.name} test set')
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def collision_rate_plot(closed, path):
    """Grouped bars: collision rate per scenario type and policy."""
    types = list(closed)
    policies = list(next(iter(closed.values())).keys())
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    width = 0.8 / max(len(policies), 1)
    for k, policy in enumerate(policies):
        rates = [100 * closed[t][policy]['collision_rate'] for t in types]
        ax.bar(np.arange(len(types)) + k * width, rates, width,
               label=POLICY_TITLES.get(policy, policy))
    ax.set_xticks(np.arange(len(types)) + width * (len(policies) - 1) / 2, types)
    ax.set(ylabel='collision rate (%)', ylim=(0, 105),
           title='Closed loop: collisions by scenario type')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def ablation_plot(ablations, path):
    """One panel per ablation factor: AP on both test sets against the factor's value."""
    factors = list(ablations)
    fig = Figure(figsize=(3.2 * max(len(factors), 1), 3.4))
    axes = np.atleast_1d(fig.subplots(1, max(len(factors), 1)))
    for ax, factor in zip(axes, factors):
        values = list(ablations[factor])
        for set_name in ('nominal', 'critical'):
            ap = [100 * (ablations[factor][v].get(set_name, {}).get('ap') or np.nan)
                  for v in values]
            ax.plot(range(len(values)), ap, marker='o', label=set_name)
        ax.set_xticks(range(len(values)), values)
        ax.set(title=factor, ylabel='AP (%)')
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def actionable_sections(actionable):
    """Return the report lines of calibration, threshold modes and the shift study."""
    if not actionable:
        return []
    parts = ['', '## Calibration (ECE in %, before -> after; AUROC before -> after)', '',
             '| set | method | map | ECE 10 bins | ECE 15 bins | AUROC |',
             '|---|---|---|---|---|---|']
    for set_name, rows in actionable['calibration'].items():
        for method, r in rows.items():
            auroc = (f'{_pct(r["auroc_before"])} -> {_pct(r["auroc_after"])}'
                     if 'auroc_before' in r else '–')
            parts.append(f'| {set_name} | {method} | {r["map"]} | {_pct(r["ece10_before"])} -> '
                         f'{_pct(r["ece10_after"])} | {_pct(r["ece15_before"])} -> '
                         f'{_pct(r["ece15_after"])} | {auroc} |')
    parts += ['', '## Threshold modes (RiskMonitor, test frames one by one, %)', '',
              '| mode | budget | threshold | nominal: alarms on safe frames | nominal: missed '
              'collision frames | critical: alarms on safe frames | critical: missed collision '
              'frames |', '|---|---|---|---|---|---|---|']
    for mode, r in actionable['threshold_modes'].items():
        budget = r.get('false_alarm_budget', r.get('miss_budget'))
        budget = '–' if budget is None else _pct(budget)
        if 'refused' in r:
            parts.append(f'| {mode} | {budget} | refused: {r["refused"]} | | | | |')
            continue
        parts.append(f'| {mode} | {budget} | {r["threshold"]:.3f} | '
                     f'{_pct(r.get("nominal_false_alarm_rate"))} | '
                     f'{_pct(r.get("nominal_miss_rate"))} | '
                     f'{_pct(r.get("critical_false_alarm_rate"))} | '
                     f'{_pct(r.get("critical_miss_rate"))} |')
    sh = actionable.get('shift')
    if sh:
        parts += ['', f'## Shift warning: a RiskMonitor trained without {sh["held_out_kind"]} '
                      'scenes', '',
                  '| signal | AUROC (held-out kind vs the others, test frames) |', '|---|---|',
                  f'| token distance (shift score) | {_pct(sh["token_distance_auroc"])} |',
                  f'| member spread | {_pct(sh["member_spread_auroc"])} |', '',
                  f'Warnings (shift score over its validation 99th percentile): '
                  f'{_pct(sh["warn_rate_in_distribution"])} % of the other kinds\' frames, '
                  f'{_pct(sh["warn_rate_held_out"])} % of the held-out kind\'s.']
        if 'held_out_ap_without_kind' in sh:
            parts += ['', f'Risk AP on the held-out kind\'s frames: '
                          f'{_pct(sh["held_out_ap_without_kind"])} % without it in training, '
                          f'{_pct(sh["held_out_ap_with_kind"])} % with it.']
    return parts


def write_report(out_dir, results, scores, test_sets):
    """Write report.md and the plots; return the list of files written."""
    out = Path(out_dir)
    plots = out / 'plots'
    plots.mkdir(parents=True, exist_ok=True)
    written = []
    for set_name, eval_set in test_sets.items():
        path = plots / f'pr_curves_{set_name}.png'
        pr_curves_plot(scores, eval_set, list(results['open_loop'][set_name]), path)
        written.append(path)
    path = plots / 'closed_loop_collision_rate.png'
    collision_rate_plot(results['closed_loop'], path)
    written.append(path)
    path = plots / 'ablations.png'
    ablation_plot(results['ablations'], path)
    written.append(path)
    text = markdown(results)
    text += '\n## Plots\n\n' + '\n'.join(f'![{p.stem}](plots/{p.name})' for p in written) + '\n'
    (out / 'report.md').write_text(text)
    return [out / 'report.md', *written]
