// The HTML replay's player: unpacks the positions (see notebook/packing.py), then plays
// them with a time slider, play/pause and speed. Needs cloth.js before it.
"use strict";

async function softbodyInflate(b64) {
  const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

async function softbodyUnpack(data) {
  // zigzag uint16 frame-to-frame differences, x plane then y plane, low bytes before
  // high bytes (see notebook/packing.py) -> float32 positions of every frame
  const planes = await softbodyInflate(data.positions);
  const points = data.points, frames = data.frames;
  const half = frames * points * 2; // bytes of the low plane
  const out = new Float32Array(frames * points * 2);
  const [x0, x1, y0, y1] = data.box;
  const step = [(x1 - x0) / 65535, (y1 - y0) / 65535], origin = [x0, y0];
  for (let axis = 0; axis < 2; axis++) {
    const q = new Int32Array(points);
    const s = step[axis], o = origin[axis];
    for (let f = 0; f < frames; f++) {
      const base = (axis * frames + f) * points;
      const dst = f * points * 2 + axis;
      for (let j = 0; j < points; j++) {
        const z = planes[base + j] | (planes[half + base + j] << 8);
        q[j] = (q[j] + ((z >>> 1) ^ -(z & 1))) & 0xffff;
        out[dst + 2 * j] = o + q[j] * s;
      }
    }
  }
  const masks = async (b64) => (b64 ? await softbodyInflate(b64) : null);
  return { positions: out, pinned: await masks(data.pinned), broken: await masks(data.broken) };
}

async function softbodyReplay(root, data) {
  root.classList.add("softbody-cloth");
  const style = document.createElement("style");
  style.textContent = CLOTH_STYLE;
  document.head.appendChild(style);
  root.innerHTML = `<div class="stage" tabindex="0"><div class="readout"></div></div>
    <div class="controls"><button class="play">pause</button>
    <input class="slider" type="range" min="0" max="${data.frames - 1}" value="0" step="1">
    <label>speed <select class="speed">${[0.25, 0.5, 1, 2, 4]
      .map((s) => `<option value="${s}"${s === 1 ? " selected" : ""}>${s}×</option>`)
      .join("")}</select></label><span class="clock"></span></div>`;
  const stage = root.querySelector(".stage");
  stage.style.height = `${Math.round(stage.getBoundingClientRect().width * data.aspect)}px`;
  const readout = stage.querySelector(".readout");
  const slider = root.querySelector(".slider");
  const play = root.querySelector(".play");
  const speed = root.querySelector(".speed");
  const clock = root.querySelector(".clock");
  const frames = await softbodyUnpack(data);
  // run.html?renderer=webgl2|webgl|2d draws with that (default: auto, see cloth.js)
  const renderer = new URLSearchParams(location.search).get("renderer") || "auto";
  const view = new ClothView(stage, data.palette, { bounds: data.view, renderer });
  const words = new ClothReadout(readout);
  readout.before(view.canvas);
  const per = data.points * 2, cells = data.rows * data.cols;
  let index = 0, playing = true, last = null, carried = 0;

  function show(i) {
    index = Math.max(0, Math.min(data.frames - 1, i));
    const at = (mask) => (mask ? mask.subarray(index * cells, (index + 1) * cells) : null);
    const m = data.meta[index];
    view.draw({
      positions: frames.positions.subarray(index * per, (index + 1) * per),
      rows: data.rows, cols: data.cols, rest: data.rest, scale: m.scale,
      pinned: at(frames.pinned), broken: at(frames.broken), grab: m.grab,
      obstacles: data.obstacles, plain: false,
    });
    slider.value = String(index);
    const caption = m.message ? `<div class="caption">${m.message}</div>` : "";
    words.set(`${data.lines.join("\n")}\nt = ${m.t.toFixed(2)} s · gravity ${
      m.gravity ? "on" : "off"} · random force ${m.wind > 0 ? `${m.wind.toPrecision(3)} N` : "off"
    } · pins: ${m.pins}\n${clothLegend(data.palette, m.scale_label, true, m.compress_label)}${caption}`, !playing);
    clock.textContent = `frame ${index + 1}/${data.frames}`;
    root.dataset.frame = String(index);
  }

  function tick(now) {
    if (playing && last !== null) {
      carried += ((now - last) / 1000) * data.fps * Number(speed.value);
      const whole = Math.floor(carried);
      carried -= whole;
      if (whole) show(index + whole >= data.frames ? 0 : index + whole);
    }
    last = now;
    requestAnimationFrame(tick);
  }

  const toggle = () => {
    playing = !playing;
    play.textContent = playing ? "pause" : "play";
    carried = 0;
  };
  play.addEventListener("click", toggle);
  slider.addEventListener("input", () => show(Number(slider.value)));
  stage.addEventListener("keydown", (e) => {
    if (e.key === " ") { toggle(); e.preventDefault(); }
    if (e.key === "ArrowRight") show(index + 1);
    if (e.key === "ArrowLeft") show(index - 1);
  });
  window.addEventListener("resize", () => show(index));
  show(0);
  root.dataset.mode = view.mode;
  root.dataset.ready = "1";
  requestAnimationFrame(tick);
}
