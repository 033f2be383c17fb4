"""A session report for a clinician: one self-contained HTML page.

    python -m armpose.report SESSION.csv POSTURE.csv --output report.html
                             [--calibration CAL.json] [--side right|left] [--thorax-yaw DEG]
                             [--title TEXT]

The page needs nothing but itself: the figures are PNG data URIs, the style is inline, there
is no script. Sections: patient and calibration, clinical angles over time (ISB,
armpose.clinical), range of motion, a timeline of the status flags (gyro-only, gimbal, out of
reach, rejected, model mismatch, ...), data quality counts and, for a simulated session,
the angles' error against the simulator's truth.
"""
import argparse
import base64
import datetime
import html
import io
import json
import sys

import numpy as np

from armpose import clinical, kinematics, session as session_io

# Rows of the flags timeline: (label, estimator bits, clinical bits).
TIMELINE = (
    ('initialising', 1, 0),
    ('gyro-only', 4, 0),
    ('gimbal (shoulder/wrist)', 16 | 32, clinical.FLAG_GIMBAL_SHOULDER | clinical.FLAG_GIMBAL_WRIST),
    ('out of reach', 8, 0),
    ('input rejected', 64, 0),
    ('sensor saturated', 128 | 256, 0),
    ('restarted', 512, 0),
    ('pose stale', 1024, 0),
    ('slip / model mismatch', 2048, 0),
)

STYLE = """
body { font-family: 'DejaVu Sans', Arial, sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; border-bottom: 2px solid #3a6ea5; padding-bottom: .2em; }
h2 { font-size: 1.2em; color: #3a6ea5; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .5em 0; }
th, td { border: 1px solid #bbb; padding: .25em .6em; text-align: right; }
th { background: #eef3f9; }
td.name, th.name { text-align: left; }
img { max-width: 100%; border: 1px solid #ddd; }
.note { color: #555; font-size: .9em; }
.ok { color: #2a7a2a; } .warn { color: #b25b00; }
"""


def _figure_png(fig):
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=90)
    return base64.b64encode(buffer.getvalue()).decode('ascii')


def _img(data, alt):
    return f'<img class="figure" alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    return plt


def _thin(n, limit=4000):
    """Every k-th sample: a page of figures, not the 1 kHz data, is what a reader needs."""
    return slice(None, None, max(1, int(np.ceil(n / limit))))


def angles_figure(columns, truth=None):
    plt = _plt()
    keep = _thin(len(columns['t']))
    t = columns['t'][keep]
    fig, axes = plt.subplots(len(clinical.ANGLES), 1, figsize=(11, 12), sharex=True)
    for ax, name in zip(axes, clinical.ANGLES):
        ax.plot(t, columns[f'{name}_deg'][keep], lw=1.0, color='#3a6ea5', label='estimate')
        if truth is not None:
            ax.plot(t, truth[name][keep], lw=0.8, color='#c0392b', ls='--', label='simulated truth')
        ax.set_ylabel(f'{name}\n[deg]', fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_title(clinical.LABELS[name], fontsize=9, loc='left')
    axes[-1].set_xlabel('time [s]')
    if truth is not None:
        axes[0].legend(fontsize=8, loc='upper right')
    fig.tight_layout()
    data = _figure_png(fig)
    plt.close(fig)
    return data


def timeline_masks(flags):
    flags = np.asarray(flags, dtype=np.int64)
    estimator = flags & 0xFFFF
    extra = flags >> clinical.CLINICAL_SHIFT
    return {label: ((estimator & bits) != 0) | ((extra & cbits) != 0)
            for label, bits, cbits in TIMELINE}


def timeline_figure(t, masks):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(11, 3.2))
    labels = list(masks)
    for row, label in enumerate(labels):
        mask = masks[label]
        if np.any(mask):
            edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
            starts, ends = np.where(edges == 1)[0], np.where(edges == -1)[0] - 1
            period = np.median(np.diff(t)) if len(t) > 1 else 0.001
            ax.broken_barh([(t[s], max(t[e] - t[s], period)) for s, e in zip(starts, ends)],
                           (row - 0.4, 0.8), color='#d98c1f')
    ax.set_yticks(range(len(labels)))
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_ylim(-0.6, len(labels) - 0.4)
    ax.set_xlim(t[0], t[-1] if len(t) > 1 else t[0] + 1)
    ax.set_xlabel('time [s]')
    ax.grid(alpha=0.3, axis='x')
    fig.tight_layout()
    data = _figure_png(fig)
    plt.close(fig)
    return data


def truth_angles(session, settings):
    """Clinical angles of the simulator's truth (true_qs, true_theta4..7), or None."""
    needed = [f'true_qs{i}' for i in range(4)] + [f'true_theta{i}' for i in range(4, 8)]
    if not all(name in session for name in needed):
        return None
    qs = np.stack([session[f'true_qs{i}'] for i in range(4)], -1)
    qe = kinematics.elbow_quat(session['true_theta4'])
    qw = kinematics.zxz_to_quat(np.stack([session[f'true_theta{i}'] for i in (5, 6, 7)], -1))
    angles, _ = clinical.clinical_angles(qs, qe, qw, np.deg2rad(settings['thorax_yaw_deg']),
                                         settings['side'])
    return angles


def _wrapped_difference(a, b):
    return (a - b + 180.0) % 360.0 - 180.0


def _table(headers, rows, name_columns=1):
    head = ''.join(f'<th class="name">{html.escape(h)}</th>' if i < name_columns
                   else f'<th>{html.escape(h)}</th>' for i, h in enumerate(headers or ()))
    body = []
    for row in rows:
        cells = ''.join(f'<td class="name">{c}</td>' if i < name_columns else f'<td>{c}</td>'
                        for i, c in enumerate(row))
        body.append(f'<tr>{cells}</tr>')
    thead = f'<thead><tr>{head}</tr></thead>' if headers else ''
    return f'<table>{thead}<tbody>{"".join(body)}</tbody></table>'


def _patient_section(session, calibration, settings):
    rows = [('arm', html.escape(settings['side'])),
            ('thorax yaw (patient facing)', f"{settings['thorax_yaw_deg']:g} deg from the robot's +x")]
    geometry = session_io.comment_fields(session.comments, 'geometry') or {}
    if calibration:
        rows += [('upper arm', f"{1e3 * calibration['upper_arm_m']:.1f} mm"),
                 ('forearm', f"{1e3 * calibration['forearm_m']:.1f} mm"),
                 ('shoulder centre (robot frame)',
                  ', '.join(f'{1e3 * v:.1f}' for v in calibration['shoulder_m']) + ' mm')]
        uncertainty = calibration.get('uncertainty', {})
        if 'upper_arm_m' in uncertainty:
            rows.append(('length uncertainty (1 sigma)',
                         f"{1e3 * uncertainty['upper_arm_m']:.2f} / "
                         f"{1e3 * uncertainty.get('forearm_m', float('nan')):.2f} mm"))
        quality = calibration.get('quality', {})
        if quality:
            verdict = html.escape(str(quality.get('verdict', '')))
            reasons = '; '.join(html.escape(str(r)) for r in quality.get('reasons', []))
            rows.append(('calibration quality', verdict + (f' ({reasons})' if reasons else '')))
        if 'samples_used' in calibration:
            rows.append(('calibration samples', f"{calibration['samples_used']}"))
    elif geometry:
        rows += [('upper arm', f"{1e3 * float(geometry.get('upper_arm', 'nan')):.1f} mm (settings)"),
                 ('forearm', f"{1e3 * float(geometry.get('forearm', 'nan')):.1f} mm (settings)"),
                 ('calibration', '<span class="warn">none given: nominal settings</span>')]
    return _table(None, rows)


def build(session_path, posture_path, calibration_path=None, side=None, thorax_yaw_deg=None,
          title=None):
    """The report's HTML text and a dict of what it found (for the command line)."""
    session = session_io.read_session(session_path, required=['t'])
    posture = session_io.read_posture(posture_path)
    calibration = None
    if calibration_path:
        with open(calibration_path, encoding='utf-8') as handle:
            calibration = json.load(handle)
    settings = clinical.patient_settings(side, thorax_yaw_deg, calibration_path)
    columns = clinical.from_posture(posture, settings['thorax_yaw_deg'], settings['side'])
    result = clinical.summary(columns)
    truth = truth_angles(session, settings)
    if truth is not None and len(truth['elbow_flexion']) != len(columns['t']):
        truth = None
    t = columns['t']
    masks = timeline_masks(columns['flags'])
    period = np.concatenate([np.diff(t), np.diff(t)[-1:]]) if len(t) > 1 else np.zeros(len(t))

    rom_rows = []
    for name in clinical.ANGLES:
        entry = result['angles'][name]
        if 'min_deg' not in entry:
            rom_rows.append((html.escape(clinical.LABELS[name]), name, '-', '-', '-', '-'))
            continue
        rom_rows.append((html.escape(clinical.LABELS[name]), f'<code>{name}</code>',
                         f"{entry['min_deg']:.1f}", f"{entry['max_deg']:.1f}",
                         f"{entry['range_deg']:.1f}", f"{entry.get('peak_speed_dps', 0):.0f}"))
    flag_rows = [(html.escape(label), f'{int(np.sum(mask))}', f'{float(np.sum(period[mask])):.3f}',
                  f'{100.0 * np.mean(mask) if len(mask) else 0:.2f}')
                 for label, mask in masks.items()]
    non_finite = int(np.sum(~np.isfinite(columns['elbow_flexion_deg'])))
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    rate = (len(t) - 1) / duration if duration > 0 else float('nan')
    quality_rows = [('session rows', f'{len(session["t"])}'),
                    ('posture rows', f'{len(t)}'),
                    ('duration', f'{duration:.2f} s at {rate:.0f} Hz'),
                    ('rows without a posture (nan)', f'{non_finite}'),
                    ('samples flagged (any flag but tracking/initialising)',
                     f"{int(np.sum((columns['flags'] & ~0x3) != 0))}")]
    accuracy = ''
    found = {'summary': result, 'settings': settings, 'truth': truth is not None}
    if truth is not None:
        settle = t >= t[0] + 2.0
        errors = {name: float(np.sqrt(np.nanmean(_wrapped_difference(
            columns[f'{name}_deg'][settle], truth[name][settle]) ** 2)))
            for name in clinical.ANGLES}
        found['truth_rms_deg'] = errors
        accuracy = ('<h2>Accuracy against the simulated truth</h2>'
                    '<p class="note">RMS after the first 2 s (the filter settling); the '
                    'session comes from the simulator, whose true posture is known.</p>'
                    + _table(['angle', 'RMS error [deg]'],
                             [(f'<code>{n}</code>', f'{e:.3f}') for n, e in errors.items()]))
    comments = ''.join(f'<li><code>{html.escape(c)}</code></li>' for c in session.comments[:3])
    heading = html.escape(title or 'Arm posture session report')
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<title>{heading}</title><style>{STYLE}</style></head>
<body>
<h1>{heading}</h1>
<p class="note">Session <code>{html.escape(str(session_path))}</code>, posture
<code>{html.escape(str(posture_path))}</code>; written {datetime.date.today().isoformat()}.</p>
<h2>Patient and calibration</h2>
{_patient_section(session, calibration, settings)}
<h2>Clinical angles over time</h2>
<p class="note">ISB (Wu et al. 2005) angles in degrees: humerus relative to the thorax Y-X-Y
(plane of elevation: 0 abduction, 90 forward flexion; elevation; axial rotation, internal
positive), elbow flexion, forearm pronation (+) from the supinated anatomical position, wrist
flexion (+) and ulnar (+) deviation. A {html.escape(settings['side'])} arm.</p>
{_img(angles_figure(columns, truth), 'clinical angles over time')}
<h2>Range of motion</h2>
{_table(['movement', 'coordinate', 'min [deg]', 'max [deg]', 'range [deg]', 'peak speed [deg/s]'], rom_rows, 2)}
<h2>Flags timeline</h2>
<p class="note">When the estimator ran on gyros alone, near a gimbal (only a sum of two angles
defined), with the wrist out of reach, with rejected input, or when the measurements stopped
fitting the model (a slipped band).</p>
{_img(timeline_figure(t, masks), 'flags timeline')}
{_table(['flag', 'samples', 'time [s]', 'share [%]'], flag_rows)}
<h2>Data quality</h2>
{_table(None, quality_rows)}
{accuracy}
<h2>Session file</h2><ul class="note">{comments}</ul>
</body></html>
"""
    return page, found


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.report',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('session', help='session CSV')
    parser.add_argument('posture', help='posture CSV (armpose-sim --output)')
    parser.add_argument('--output', '-o', required=True, help='HTML file to write')
    parser.add_argument('--calibration', help="the patient's calibration JSON")
    parser.add_argument('--title', help='page title')
    clinical.add_patient_arguments(parser)
    args = parser.parse_args(argv)
    page, found = build(args.session, args.posture, args.calibration, args.side,
                        args.thorax_yaw, args.title)
    with open(args.output, 'w', encoding='utf-8', newline='\n') as handle:
        handle.write(page)
    print(f"report: {args.output} ({len(page.encode()) / 1024:.0f} KiB, "
          f"{found['settings']['side']} arm)")
    return 0


if __name__ == '__main__':
    sys.exit(main())
