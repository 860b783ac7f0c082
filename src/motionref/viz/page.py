"""HTML pieces of the browser viewer's panel: the motion table and the findings timeline (pure).

The viewer's widgets are viser's; these are HTML blocks in its panel. Their rows and spans are
clickable through one-line inline handlers that forward the click to a real viser widget (the
"Open" text input, a finding's button), so every action still goes through viser's own messages,
and each can be done without them (type the name, pick in the dropdown, press the button).
"""

from __future__ import annotations

from html import escape

from motionref.findings import format_frames
from motionref.viz.catalog import MotionEntry
from motionref.viz.checks import TimelineSpan

STATUS_COLOURS = {"ok": "#2f9e44", "invalid": "#e03131", "pending": "#868e96", "error": "#e03131",
                  "warning": "#e8590c"}
"""Text colour of a motion's status, by `MotionEntry.severity`."""

TABLE_HEIGHT_PX = 260

_LANE_PX = 9
"""Height of one timeline lane."""

TABLE_CSS = (
    f".motionref-table{{max-height:{TABLE_HEIGHT_PX}px;overflow-y:auto;font-size:0.78em;"
    "margin:0 0.5em 0.5em 0.5em;border:1px solid #dee2e6;border-radius:4px}"
    ".motionref-table table{width:100%;border-collapse:collapse}"
    ".motionref-table th{position:sticky;top:0;background:#f8f9fa;text-align:left;padding:2px 4px}"
    ".motionref-table td{padding:2px 4px;vertical-align:top}"
    ".motionref-table tr{cursor:pointer}"
    ".motionref-row td{border-top:1px solid #e9ecef}"
    ".motionref-row td:first-child{overflow-wrap:anywhere;width:55%}"
    ".motionref-row td.n{text-align:right;white-space:nowrap}"
    ".motionref-row td.s{white-space:nowrap}"
    + "".join(f".motionref-row.{k} td.s{{color:{c}}}" for k, c in STATUS_COLOURS.items())
    + ".motionref-row.invalid td.s{font-weight:600}"
    + ".motionref-error td{padding-top:0;color:#c92a2a;overflow-wrap:anywhere}"
    ".motionref-table tr:hover{background:#f1f3f5}"
)
"""The table's style sheet (one per table, so rows carry class names only)."""

_OPEN_BY_NAME = (
    "const r=event.target.closest('[data-name]');const l=document.querySelector('label[for=\"{uuid}\"]');"
    "if(!r||!l)return;const i=l.closest('.mantine-Flex-root').querySelector('input');if(!i)return;"
    "Object.getOwnPropertyDescriptor(HTMLInputElement.prototype,'value').set.call(i,r.dataset.name);"
    "i.dispatchEvent(new Event('input',{{bubbles:true}}))"
)
"""Table click: type the clicked row's motion name into the viser text input ``{uuid}`` (its
label's ``for``), which opens that motion."""

_PRESS_BUTTON = (
    "const l=this.dataset.button;for(const b of document.querySelectorAll('button'))"
    "{if(b.textContent.trim()===l){b.click();break}}"
)
"""Span click: press the viser button of the span's finding."""


def _handler(js: str) -> str:
    """An inline handler attribute value running ``js`` as a function body (``this`` = element)."""
    return escape(f"(function(){{{js}}}).call(this)", quote=True)


def css_string(text: str) -> str:
    """``text`` as a quoted CSS string, every character but letters, digits, ``_`` and ``-``
    escaped (safe inside ``<style>``, whatever the text holds)."""
    return '"' + "".join(c if c.isascii() and (c.isalnum() or c in "_-") else f"\\{ord(c):x} " for c in text) + '"'


def motion_table_html(entries: list[MotionEntry], open_input_uuid: str) -> str:
    """A scrollable table of motions: name, frames, duration, status, and the error of an invalid
    motion under its row. Clicking a row types its name into the viser text input
    ``open_input_uuid`` (which opens it). The current row is highlighted by
    `current_row_html`, so switching motions does not redraw the table."""
    rows = []
    for e in entries:
        frames = "?" if e.frames is None else str(e.frames)
        duration = "?" if e.duration is None else f"{e.duration:.2f} s"
        name = escape(e.name, quote=True)
        classes = " ".join(dict.fromkeys((e.status, e.severity)))
        rows.append(
            f'<tr class="motionref-row {classes}" data-name="{name}" data-status="{e.status}">'
            f'<td>{escape(e.name)}</td><td class="n">{frames}</td><td class="n">{duration}</td>'
            f'<td class="s">{escape(e.status_text())}</td></tr>'
        )
        if e.error:
            rows.append(f'<tr class="motionref-error" data-name="{name}"><td colspan="4">{escape(e.error)}</td></tr>')
    if not rows:
        rows.append('<tr><td colspan="4" style="color:#868e96">no motion matches</td></tr>')
    handler = _handler(_OPEN_BY_NAME.format(uuid=open_input_uuid.replace('"', "")))
    return (
        f'<style>{TABLE_CSS}</style><div class="motionref-table" onclick="{handler}"><table>'
        '<thead><tr><th>motion</th><th style="text-align:right">frames</th>'
        '<th style="text-align:right">length</th><th>status</th></tr></thead>'
        f'<tbody>{"".join(rows)}</tbody></table></div>'
    )


def current_row_html(name: str | None) -> str:
    """A style sheet highlighting the table row (and error row) of motion ``name``."""
    if name is None:
        return ""
    selector = f"[data-name={css_string(name)}]"
    return (f"<style>.motionref-row{selector},.motionref-error{selector}"
            "{background:#e7f5ff}"
            f".motionref-row{selector} td{{font-weight:600}}</style>")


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
        title = escape(f"{format_frames(span.finding.frames)}: {span.finding.code} — {span.finding.message}", quote=True)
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
