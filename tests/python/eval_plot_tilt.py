#!/usr/bin/env python3
"""Plots error and detection against tilt angle for the `tilt` scene (like the thesis' figures
5.3 and 5.4), ours against the reference, one line per site.

usage: eval_plot_tilt.py OURS_RECORDS.json REFERENCE_RECORDS.json OUT.png
The JSON files are `skytrack_eval::Record` lists. Prints one line per site and pipeline.
"""
import json
import sys

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402


def series(records, name):
    rs = sorted((r for r in records if r['name'] == name), key=lambda r: r['tilt_deg'])
    return rs


def main():
    if len(sys.argv) != 4:
        print('usage: eval_plot_tilt.py OURS.json REFERENCE.json OUT.png', file=sys.stderr)
        sys.exit(1)
    ours = json.load(open(sys.argv[1]))
    ref = json.load(open(sys.argv[2]))
    names = sorted({r['name'] for r in ours if r['class'] != 'ball'})
    if not names:
        print('no tag records', file=sys.stderr)
        sys.exit(1)
    sites = {n: ('centre' if i == 0 else 'corner') for i, n in enumerate(names)}
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    colors = ['tab:blue', 'tab:orange', 'tab:green', 'tab:red']
    for i, name in enumerate(names):
        for label, recs, style in (('ours', ours, '-'), ('reference', ref, '--')):
            rs = series(recs, name)
            tilt = [r['tilt_deg'] for r in rs]
            det = [r['error_3d_mm'] is not None for r in rs]
            c = colors[i % len(colors)]
            lab = f'{label}, {sites[name]} ({name})'
            axes[0].plot([t for t, d in zip(tilt, det) if d],
                         [r['orientation_error_deg'] for r in rs if r['error_3d_mm'] is not None],
                         style, color=c, marker='o', ms=3, label=lab)
            axes[1].plot([t for t, d in zip(tilt, det) if d],
                         [r['error_3d_mm'] for r in rs if r['error_3d_mm'] is not None],
                         style, color=c, marker='o', ms=3, label=lab)
            y = i * 2 + (0 if label == 'ours' else 1)
            axes[2].scatter(tilt, [y] * len(tilt), c=['tab:green' if d else 'tab:red' for d in det],
                            marker='s' if label == 'ours' else 'D', s=18)
            last = max((t for t, d in zip(tilt, det) if d), default=None)
            print(f'{label:9} {sites[name]:6} {name}: detected {sum(det)}/{len(det)}, '
                  f'largest detected tilt {last if last is None else round(last, 1)} deg')
    axes[0].set(xlabel='tilt (deg)', ylabel='orientation error (deg)', title='orientation error')
    axes[1].set(xlabel='tilt (deg)', ylabel='3D position error (mm)', title='position error')
    axes[2].set(xlabel='tilt (deg)', title='detected (green) / missed (red)',
                yticks=list(range(2 * len(names))),
                yticklabels=[f'{lab} {sites[n]}' for n in names for lab in ('ours', 'ref')])
    for a in axes[:2]:
        a.grid(alpha=0.3)
        a.set_yscale('log')
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(sys.argv[3], dpi=110)
    print(f'wrote {sys.argv[3]}')


if __name__ == '__main__':
    main()
