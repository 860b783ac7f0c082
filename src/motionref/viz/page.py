"""HTML pieces of the browser viewer's panel: the motion table and the findings timeline (pure).

The viewer's widgets are viser's; these two are HTML blocks in its panel. Their rows and spans are
clickable through one-line inline handlers that forward the click to a real viser widget (the
motion dropdown, a finding's button), so every action still goes through viser's own messages and
works without them (pick in the dropdown, press the button).
"""

from __future__ import annotations

from html import escape

from motionref.viz.catalog import MotionEntry
from motionref.viz.checks import TimelineSpan

STATUS_COLOURS = {"ok": "#2f9e44", "invalid": "#e03131", "pending": "#868e96"}
"""Text colour of a motion's status."""

TABLE_HEIGHT_PX = 260

_CELL = "padding:2px 4px;vertical-align:top;"
_LANE_PX = 9
"""Height of one timeline lane."""

_PICK_OPTION = (
    "const r=event.target.closest('[data-label]');const s=document.getElementById('{uuid}');"
    "if(!r||!s)return;const l=r.dataset.label;s.click();"
    "setTimeout(()=>{{for(const o of document.querySelectorAll('[role=option]'))"
    "{{if(o.textContent===l){{o.click();break}}}}}},40)"
)
"""Table click: open the motion dropdown and pick the option of the clicked row's label."""

_PRESS_BUTTON = (
    "const l=this.dataset.button;for(const b of document.querySelectorAll('button'))"
    "{if(b.textContent.trim()===l){b.click();break}}"
)
"""Span click: press the viser button of the span's finding."""


def _handler(js: str) -> str:
    """An inline handler attribute value running ``js`` as a function body (``this`` = element)."""
    return escape(f"(function(){{{js}}}).call(this)", quote=True)


def motion_table_html(entries: list[MotionEntry], current: str | None, dropdown_uuid: str) -> str:
    """A scrollable table of motions (name, frames, duration, status; the error of an invalid
    motion), the current one highlighted; clicking a row picks it in the dropdown ``dropdown_uuid``."""
    pick = _handler(_PICK_OPTION.format(uuid=escape(dropdown_uuid, quote=True)))
    rows = []
    for e in entries:
        colour = STATUS_COLOURS.get(e.status, "#868e96")
        frames = "?" if e.frames is None else str(e.frames)
        duration = "?" if e.duration is None else f"{e.duration:.2f} s"
        style = "cursor:pointer;"
        if e.name == current:
            style += "background:#e7f5ff;font-weight:600;"
        label = escape(e.label(), quote=True)
        attributes = (f'class="motionref-row" data-name="{escape(e.name, quote=True)}" '
                      f'data-label="{label}" data-status="{e.status}" style="{style}"')
        rows.append(
            f'<tr {attributes}><td style="{_CELL}border-top:1px solid #e9ecef;overflow-wrap:anywhere">'
            f'{escape(e.name)}</td><td style="{_CELL}border-top:1px solid #e9ecef;text-align:right">{frames}</td>'
            f'<td style="{_CELL}border-top:1px solid #e9ecef;text-align:right;white-space:nowrap">{duration}</td>'
            f'<td style="{_CELL}border-top:1px solid #e9ecef;color:{colour};white-space:nowrap">'
            f'{escape(e.status_text())}</td></tr>'
        )
        if e.error:
            rows.append(
                f'<tr class="motionref-error" data-label="{label}" style="{style}">'
                f'<td colspan="4" style="{_CELL}padding-top:0;color:#c92a2a;overflow-wrap:anywhere">'
                f'{escape(e.error)}</td></tr>'
            )
    if not rows:
        rows.append('<tr><td colspan="4" style="padding:4px;color:#868e96">no motion matches</td></tr>')
    return (
        f'<div class="motionref-table" style="max-height:{TABLE_HEIGHT_PX}px;overflow-y:auto;'
        'font-size:0.78em;margin:0 0.5em 0.5em 0.5em;border:1px solid #dee2e6;border-radius:4px" '
        f'onclick="{pick}">'
        '<table style="width:100%;border-collapse:collapse">'
        '<thead><tr style="position:sticky;top:0;background:#f8f9fa;text-align:left">'
        '<th style="padding:2px 4px;width:55%">motion</th><th style="padding:2px 4px;text-align:right">frames</th>'
        '<th style="padding:2px 4px;text-align:right">length</th><th style="padding:2px 4px">status</th>'
        f'</tr></thead><tbody>{"".join(rows)}</tbody></table></div>'
    )


def finding_button_label(span_or_index: int, text: str) -> str:
    """The label of a finding's button: ``#3 frames 12-40 · joint_limit`` (unique by number)."""
    return f"#{span_or_index + 1} {text}"


def timeline_html(spans: list[TimelineSpan], labels: dict[int, str], frames: int, frame: int) -> str:
    """A bar of the motion's length, one lane per finding code with a coloured span per finding,
    and a playhead at ``frame``; clicking a span presses the button ``labels[span.index]`` (which
    jumps to the finding's first frame)."""
    press = _handler(_PRESS_BUTTON)
    lanes = max((s.lane for s in spans), default=-1) + 1
    parts = []
    codes: dict[int, str] = {}
    for span in spans:
        codes.setdefault(span.lane, span.finding.code)
        label = labels.get(span.index)
        if label is None:
            continue
        title = escape(f"{span.finding.frames_text()}: {span.finding.code} — {span.finding.message}", quote=True)
        top = 2 + span.lane * _LANE_PX
        parts.append(
            f'<div class="motionref-span" data-button="{escape(label, quote=True)}" '
            f'data-frame="{span.first_frame}" data-code="{escape(span.finding.code, quote=True)}" '
            f'title="{title}" onclick="{press}" style="position:absolute;top:{top}px;'
            f'height:{_LANE_PX - 2}px;left:{span.left:.3f}%;width:{span.width:.3f}%;'
            f'background:{span.colour};opacity:0.85;cursor:pointer;border-radius:2px"></div>'
        )
    head = 0.0 if frames <= 0 else 100.0 * (frame + 0.5) / frames
    parts.append(
        f'<div class="motionref-playhead" style="position:absolute;top:0;bottom:0;left:{head:.3f}%;'
        'width:2px;margin-left:-1px;background:#1c7ed6;pointer-events:none"></div>'
    )
    height = 4 + max(lanes, 1) * _LANE_PX
    legend = " · ".join(escape(codes[lane]) for lane in sorted(codes)) or "no findings with frames"
    last = max(frames - 1, 0)
    return (
        '<div style="margin:0 0.75em 0.5em 0.75em;font-size:0.7em;color:#868e96">'
        f'<div class="motionref-timeline" style="position:relative;height:{height}px;background:#f1f3f5;'
        f'border:1px solid #dee2e6;border-radius:3px">{"".join(parts)}</div>'
        f'<div style="display:flex;justify-content:space-between;gap:0.5em"><span>0</span>'
        f'<span style="text-align:center">{legend}</span><span>{last}</span></div></div>'
    )
