"""What `riskmonitor score` and the demo show of scored bags: a table, names and PNG plots."""
import dataclasses

import numpy as np

from riskmonitor_ros import fused_scoring, plots

METRIC_COLUMNS = ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'pr100')


def bag_names(results):
    """Return a distinct file-name stem per bag."""
    names, seen = [], {}
    for r in results:
        stem = r.path.stem if r.path.suffix == '.mcap' else r.path.name
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f'{stem}_{seen[stem]}')
    return names


def _pct(stats, key):
    value = stats.get('metrics', {}).get(key)
    return '-' if value is None else f'{100 * value:.1f}'


def format_table(summary, names):
    """Return the per-bag summary table, metrics in percent."""
    header = (f'{"bag":<24} {"frames":>7} {"seqs":>5} {"alarms":>7} {"events":>6} '
              f'{"collide":>7}' + ''.join(f' {k.upper():>6}' for k in METRIC_COLUMNS))
    rows = [header]
    for name, stats in [*zip(names, summary['bags']), ('all', summary['all'])]:
        collide = stats.get('collision_frames', '-')
        rows.append(f'{name[:24]:<24} {stats["frames"]:>7} {stats["sequences"]:>5} '
                    f'{stats["alarms"]:>7} {stats["brake_events"]:>6} {collide:>7}'
                    + ''.join(f' {_pct(stats, k):>6}' for k in METRIC_COLUMNS))
    return '\n'.join(rows)


def format_inputs(summary, names, fused_threshold, geometry='auto'):
    """Return the line (and one per bag, for several) of the frames each `inputs` scored."""
    def line(stats):
        n = stats['inputs']
        return (f'{n[fused_scoring.FUSED]} frames {fused_scoring.FUSED}, '
                f'{n[fused_scoring.TOKENS]} {fused_scoring.TOKENS} alone')
    rows = [f"inputs ({geometry}): {line(summary['all'])}; fused frames brake at "
            f'{fused_threshold:.3f}, the fusion\'s threshold']
    if len(names) > 1:
        rows += [f'  {name}: {line(stats)}' for name, stats in zip(names, summary['bags'])]
    return '\n'.join(rows)


def _subtitle(stats):
    text = (f'{stats["frames"]} frames, {stats["sequences"]} sequences, {stats["alarms"]} '
            f'frames braked in {stats["brake_events"]} brake events')
    if 'auroc' in stats.get('metrics', {}):
        text += f'; AUROC {_pct(stats, "auroc")} %, AP {_pct(stats, "ap")} %'
    return text


def write_plots(results, names, summary, settings, out, fused_threshold=None):
    """Write the risk timelines, PR and ROC curves and reliability diagram; return the paths.

    fused_threshold: the brake threshold of frames fused with geometry (BagScores.fused).
    """
    written = [plots.risk_timeline(r, settings, out / f'risk_{name}.png', name, _subtitle(s),
                                   fused_threshold)
               for r, name, s in zip(results, names, summary['bags'])]
    labelled = [(name, r.labels, r.risk) for r, name in zip(results, names) if r.labelled]
    if not labelled:
        return written
    if fused_threshold is not None and all(r.fused is not None and r.fused.all()
                                           for r in results if r.labelled):
        settings = dataclasses.replace(settings, threshold=fused_threshold)  # the alarms' own
    curves = [('all', np.concatenate([c[1] for c in labelled]),
               np.concatenate([c[2] for c in labelled]))]
    if len(labelled) > 1:
        curves += labelled[:8]
    both = [c for c in curves if 0 < c[1].sum() < c[1].size]
    if both:
        written.append(plots.pr_curve(both, settings.threshold, out / 'pr.png'))
        written.append(plots.roc_curve(both, settings.threshold, out / 'roc.png'))
    written.append(plots.reliability_diagram(curves[0][1], curves[0][2],
                                             out / 'reliability.png'))
    return written
