// The view: shows the frames the kernel streams, turns pointer input into camera messages, reports its size.
// The kernel owns the camera; the view sends only relative moves (orbit, zoom, pan), batched per frame, so
// nothing here has to agree with the kernel's camera state.
import { ORBIT_DEG_PER_PX } from "./offline.js";
import { createPicking } from "./picking.js";

// Camera moves sent but not yet answered by a frame, beyond which new moves wait for the next frame: one
// message per frame while dragging. They go as soon as the frame arrives, not once it is shown, so the kernel
// renders the next frame while the browser decodes and paints this one (measured on the hatched protease:
// 18–19 fps against 14.7, the same latency; with pointerrawupdate, below, 10 ms less). A move unanswered for
// UNSHOWN_TIMEOUT_MS, or for three times as long as the last moves took to be answered (a large scene's frames
// may take longer), no longer holds the others back: the kernel had nothing to draw for it; its latency still
// counts if a frame shows it within FORGET_MS.
const MAX_UNSHOWN_MOVES = 1;
const UNSHOWN_TIMEOUT_MS = 400;
const FORGET_MS = 10000;
const WHEEL_ZOOM_PER_PX = 0.0015;
// A press that moves less than this before it is let go is a click (picking.js), not a drag: the camera does
// not move until the pointer has gone this far, and then by the whole way from the press.
const CLICK_SLOP_PX = 4;

function make(tag, className, props = {}) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  return Object.assign(node, props);
}

export function createView({ model, sender }) {
  const view = make("div", "sline-view", {
    tabIndex: 0,
    title: "click: select · drag: orbit · right/shift-drag: pan · wheel: zoom · double-click: fit",
  });
  const img = make("img", "sline-frame", { alt: "sline-widget view", draggable: false });
  // streamed frames are drawn over the image: decoded into a bitmap off the main thread, without the Blob-URL
  // load an <img> makes (measured on the hatched protease: 10 ms less from arrival to display)
  const stream = make("canvas", "sline-stream", { hidden: true });
  const bitmaps = stream.getContext("bitmaprenderer");
  const message = make("div", "sline-message", { hidden: true, title: "click to hide" });
  const handle = make("div", "sline-resize", { title: "drag to resize the view" });
  view.append(img, stream, message, handle);
  const picking = createPicking({ model, sender, view, shownSeq: () => (shownSeq > 0 ? shownSeq : null) });

  // -- size: the trait size, narrowed by the cell; the kernel renders what is shown × devicePixelRatio ----
  function applySize() {
    view.style.width = `${model.get("width")}px`;
    view.style.height = `${model.get("height")}px`;
  }
  let reported = "";
  let resizeTimer = 0;
  function reportSize() {
    const width = view.clientWidth,
      height = view.clientHeight,
      ratio = window.devicePixelRatio || 1;
    if (!width || !height) return; // not laid out (a hidden tab)
    const key = `${width}x${height}@${ratio}`;
    if (key === reported) return;
    reported = key;
    sender.send("resize", { width, height, pixel_ratio: ratio });
  }
  const observer = new ResizeObserver(() => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(reportSize, reported ? 80 : 0);
  });
  observer.observe(view);
  let ratioQuery = null;
  function watchRatio() {
    ratioQuery?.removeEventListener("change", onRatio);
    ratioQuery = window.matchMedia(`(resolution: ${window.devicePixelRatio || 1}dppx)`);
    ratioQuery.addEventListener("change", onRatio);
  }
  function onRatio() {
    reportSize();
    watchRatio();
  }
  watchRatio();

  // -- frames: show each, then acknowledge it (the kernel keeps at most max_unacked in flight) --------------
  // id of a message with camera moves → {events: the times of the pointer events merged into it, sent,
  // answered: whether a frame that shows them has arrived}
  const pending = new Map();
  const decoded = []; // frames decoded since the last animation frame
  const acks = []; // acknowledgements of shown frames, sent with the next message
  let url = null;
  let shownSeq = -Infinity;
  async function showFrame() {
    const bytes = model.get("frame");
    if (!bytes || !bytes.byteLength) return;
    const seq = model.get("frame_seq");
    const format = model.get("frame_format");
    const info = model.get("frame_info") || {};
    const arrived = performance.now();
    answered(info);
    if (batch.events.length) flush(false);
    const frame = await (format === "png" || !bitmaps ? intoImage : intoCanvas)(bytes, `image/${format}`);
    // not decoded (a newer frame took the image first, or the data is bad), or older than what is shown
    if (!frame || seq < shownSeq || seq !== model.get("frame_seq")) {
      frame?.discard();
      decoded.push({ seq, format, superseded: true });
      flushNextFrame();
      return;
    }
    frame.show();
    shownSeq = seq;
    view.dataset.frameSeq = String(seq); // hooks for tests and the benchmark
    view.dataset.frameFormat = format;
    decoded.push({ seq, format, info, arrived });
    flushNextFrame(); // shown in that animation frame: its acknowledgement is written then
  }

  // each decodes a frame: null if it cannot, else how to show it or let it go
  async function intoImage(bytes, type) {
    const next = URL.createObjectURL(new Blob([bytes], { type }));
    img.src = next;
    try {
      await img.decode();
    } catch {
      URL.revokeObjectURL(next);
      return null;
    }
    return {
      show() {
        if (url) URL.revokeObjectURL(url);
        url = next;
        stream.hidden = true;
      },
      discard: () => URL.revokeObjectURL(next),
    };
  }
  async function intoCanvas(bytes, type) {
    let bitmap;
    try {
      bitmap = await (typeof ImageDecoder === "undefined"
        ? createImageBitmap(new Blob([bytes], { type }))
        : decodeBitmap(bytes, type));
    } catch {
      return null;
    }
    return {
      show() {
        if (stream.width !== bitmap.width) stream.width = bitmap.width;
        if (stream.height !== bitmap.height) stream.height = bitmap.height;
        bitmaps.transferFromImageBitmap(bitmap);
        stream.hidden = false;
      },
      discard: () => bitmap.close(),
    };
  }

  // WebCodecs (Chromium, in a secure context such as 127.0.0.1 or https) decodes the message's bytes as they
  // are; a Blob, the other way in, is registered with Chromium's browser process first (measured on the
  // hatched protease: 6 ms less from arrival to display)
  async function decodeBitmap(bytes, type) {
    const decoder = new ImageDecoder({ data: bytes, type });
    try {
      const { image } = await decoder.decode();
      try {
        return await createImageBitmap(image);
      } finally {
        image.close();
      }
    } finally {
      decoder.close();
    }
  }

  const answerTimes = []; // how long the last moves took from sending to the arrival of their frame
  function answered(info) {
    const input = info.input;
    if (!input || input.view !== sender.view) return;
    const now = performance.now();
    for (const [id, move] of pending) {
      if (id > input.id || move.answered) continue;
      move.answered = true;
      answerTimes.push(now - move.sent);
      if (answerTimes.length > 8) answerTimes.shift();
    }
  }
  function unshownTimeout() {
    const sorted = [...answerTimes].sort((a, b) => a - b);
    return Math.max(UNSHOWN_TIMEOUT_MS, 3 * (sorted[sorted.length >> 1] || 0));
  }

  function ackOf(frame, shown) {
    if (frame.superseded) return { type: "ack", seq: frame.seq, format: frame.format, latencies: [] };
    // every pointer event's latency, and each message's oldest (the event that waited longest for it)
    const latencies = [],
      oldest = [];
    const input = frame.info.input;
    if (input && input.view === sender.view) {
      for (const [id, { events }] of pending) {
        if (id <= input.id) {
          for (const t of events) latencies.push(shown - t);
          oldest.push(shown - events[0]);
          pending.delete(id);
        }
      }
    }
    // the kernel's clock and this one are the same machine's only when both run on it; the kernel drops
    // nonsense values
    const transit = frame.info.sent_at ? performance.timeOrigin + frame.arrived - frame.info.sent_at : null;
    return {
      type: "ack",
      seq: frame.seq,
      format: frame.format,
      latencies,
      oldest_latencies: oldest,
      shown_ms: shown,
      transit_ms: transit,
      display_ms: shown - frame.arrived,
    };
  }

  function showError() {
    const text = model.get("error");
    message.textContent = text;
    message.hidden = !text;
  }
  message.addEventListener("click", () => (message.hidden = true));

  // -- input: sent as relative moves, merged per animation frame and, while a move waits for its frame, until
  // that frame arrives. Acknowledgements wait for the next moves and go in the same message (unless no move is
  // on its way): every message makes the kernel report busy and idle, which JupyterLab answers with ~13 ms of
  // work on this thread (favicon, toolbar), the thread that shows the frames.
  const batch = { daz: 0, del: 0, zoom: 1, dx: 0, dy: 0, events: [] };
  let raf = 0;
  let lastFlush = -Infinity;
  let unshownTimer = 0;
  function unshown() {
    const now = performance.now(),
      timeout = unshownTimeout();
    let count = 0,
      oldest = Infinity;
    for (const [id, { sent, answered }] of pending) {
      if (answered) continue;
      if (now - sent < timeout) {
        count += 1;
        oldest = Math.min(oldest, sent);
      } else if (now - sent > FORGET_MS) pending.delete(id);
    }
    return { count, retry: oldest + timeout - now };
  }
  function queue(event, change) {
    // the browser may merge pointer events into one per animation frame; each counts for the latency
    const merged = event.getCoalescedEvents?.() || [];
    const times = merged.length ? merged.map((e) => e.timeStamp) : [event.timeStamp || performance.now()];
    batch.events.push(...times);
    batch.daz += change.daz || 0;
    batch.del += change.del || 0;
    batch.zoom *= change.zoom || 1;
    batch.dx += change.dx || 0;
    batch.dy += change.dy || 0;
    if (raf) return;
    // the first move after a pause goes at once; later ones are merged per animation frame
    if (performance.now() - lastFlush > 20) flush(false);
    else flushNextFrame();
  }
  function flushNextFrame() {
    if (!raf) raf = requestAnimationFrame(() => flush(true));
  }
  function flush(inAnimationFrame) {
    if (inAnimationFrame) raf = 0;
    lastFlush = performance.now();
    // a frame counts as shown in the animation frame after its decoding, not before
    if (inAnimationFrame) acks.push(...decoded.splice(0).map((f) => ackOf(f, performance.now())));
    const moving = batch.events.length > 0;
    const { count, retry } = unshown();
    const moves = moving && count < MAX_UNSHOWN_MOVES;
    // acknowledgements wait for the next moves while the kernel renders for the last ones, but no more of them
    // than leave it free to render (it keeps at most max_unacked frames unacknowledged)
    const hold = !moves && count > 0 && acks.length < (model.get("max_unacked") || 2);
    const parts = hold ? [] : acks.splice(0);
    if (moves) {
      const now = performance.timeOrigin + performance.now();
      if (batch.daz || batch.del)
        parts.push({ type: "orbit", d_azimuth: batch.daz, d_elevation: batch.del, interacting: true, sent_at: now });
      if (batch.zoom !== 1) parts.push({ type: "zoom", factor: batch.zoom, interacting: true, sent_at: now });
      if (batch.dx || batch.dy)
        parts.push({ type: "pan", dx: batch.dx, dy: batch.dy, interacting: true, sent_at: now });
    } else if ((moving || acks.length) && !unshownTimer) {
      unshownTimer = setTimeout(() => {
        unshownTimer = 0;
        flushNextFrame();
      }, retry);
    }
    if (!parts.length) return;
    const id = parts.length === 1 ? sender.send(parts[0].type, parts[0]) : sender.send("batch", { parts });
    if (moves) {
      pending.set(id, { events: batch.events, sent: performance.now(), answered: false });
      Object.assign(batch, { daz: 0, del: 0, zoom: 1, dx: 0, dy: 0, events: [] });
    }
  }

  const pointers = new Map();
  let mode = null;
  let press = null; // the one pointer pressed, until it moves past CLICK_SLOP_PX: {id, x, y, button, dragged}
  function pair() {
    const [a, b] = [...pointers.values()];
    return { dist: Math.hypot(a.x - b.x, a.y - b.y) || 1, x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 };
  }
  function onDown(e) {
    // the resize handle and the message (click to hide) are not the scene: captured by the view, their
    // click would go to it
    if (e.target === handle || e.target === message || e.button === 1) return;
    view.setPointerCapture(e.pointerId);
    press = pointers.size ? null : { id: e.pointerId, x: e.clientX, y: e.clientY, button: e.button, dragged: false };
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    mode = pointers.size >= 2 ? "pinch" : e.button === 2 || e.shiftKey ? "pan" : "orbit";
    view.focus({ preventScroll: true });
    e.preventDefault();
  }
  function onMove(e) {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    const h = view.clientHeight || 1;
    if (mode === "pinch" && pointers.size >= 2) {
      const before = pair();
      p.x = e.clientX;
      p.y = e.clientY;
      const after = pair();
      queue(e, { zoom: after.dist / before.dist, dx: (after.x - before.x) / h, dy: (after.y - before.y) / h });
      return;
    }
    if (press && !press.dragged) {
      if (Math.hypot(e.clientX - press.x, e.clientY - press.y) < CLICK_SLOP_PX) return;
      press.dragged = true;
      picking.dragging();
    }
    const dx = e.clientX - p.x,
      dy = e.clientY - p.y;
    p.x = e.clientX;
    p.y = e.clientY;
    if (!dx && !dy) return;
    if (mode === "pan") queue(e, { dx: dx / h, dy: dy / h });
    else queue(e, { daz: -dx * ORBIT_DEG_PER_PX, del: dy * ORBIT_DEG_PER_PX });
  }
  function onUp(e) {
    if (e.type === "pointerup" && press && press.id === e.pointerId && !press.dragged && press.button === 0)
      picking.click(e);
    if (press && press.id === e.pointerId) press = null;
    pointers.delete(e.pointerId);
    if (pointers.size === 1 && mode === "pinch") mode = "orbit";
    if (!pointers.size) mode = null;
  }
  function onWheel(e) {
    e.preventDefault();
    const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? view.clientHeight : 1;
    // ctrl+wheel is a trackpad pinch in Chromium and Firefox
    queue(e, { zoom: Math.exp(-e.deltaY * unit * (e.ctrlKey ? 10 : 1) * WHEEL_ZOOM_PER_PX) });
  }
  const onFit = () => sender.send("fit", {});
  const noMenu = (e) => e.preventDefault();

  view.addEventListener("pointerdown", onDown);
  // pointerrawupdate (Chromium) arrives as soon as the pointer moves, not with the next animation frame, so a
  // move can go with a frame that arrives in between
  const moveEvent = "onpointerrawupdate" in view ? "pointerrawupdate" : "pointermove";
  view.addEventListener(moveEvent, onMove);
  view.addEventListener("pointerup", onUp);
  view.addEventListener("pointercancel", onUp);
  view.addEventListener("wheel", onWheel, { passive: false });
  view.addEventListener("dblclick", onFit);
  view.addEventListener("contextmenu", noMenu);

  // the corner handle sets the widget's width and height traits
  handle.addEventListener("pointerdown", (e) => {
    e.stopPropagation();
    e.preventDefault();
    handle.setPointerCapture(e.pointerId);
    const start = { x: e.clientX, y: e.clientY, w: view.clientWidth, h: view.clientHeight };
    const size = (ev) => [
      Math.max(64, Math.round(start.w + ev.clientX - start.x)),
      Math.max(64, Math.round(start.h + ev.clientY - start.y)),
    ];
    const move = (ev) => {
      const [w, h] = size(ev);
      view.style.width = `${w}px`;
      view.style.height = `${h}px`;
    };
    const up = (ev) => {
      handle.removeEventListener("pointermove", move);
      handle.removeEventListener("pointerup", up);
      handle.removeEventListener("pointercancel", up);
      const [w, h] = size(ev);
      model.set("width", w);
      model.set("height", h);
      model.save_changes();
    };
    handle.addEventListener("pointermove", move);
    handle.addEventListener("pointerup", up);
    handle.addEventListener("pointercancel", up);
  });

  model.on("change:frame_seq", showFrame);
  model.on("change:error", showError);
  model.on("change:width", applySize);
  model.on("change:height", applySize);
  applySize();
  showFrame();
  showError();

  return {
    element: view,
    showMessage(text) {
      message.textContent = text;
      message.hidden = !text;
    },
    destroy() {
      observer.disconnect();
      picking.destroy();
      clearTimeout(resizeTimer);
      ratioQuery?.removeEventListener("change", onRatio);
      if (raf) cancelAnimationFrame(raf);
      clearTimeout(unshownTimer);
      model.off("change:frame_seq", showFrame);
      model.off("change:error", showError);
      model.off("change:width", applySize);
      model.off("change:height", applySize);
      if (url) URL.revokeObjectURL(url);
    },
  };
}
