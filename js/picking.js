// Picking in the view. A click (a press that did not move past the drag threshold, told apart by view.js) asks
// the kernel which structure lies under it (`pick`: the kernel sets `selected`); a pointer resting over the view
// asks which one to name in a tooltip (`hover`, at most one on its way and one every HOVER_INTERVAL_MS). Both
// are answered from the structure-id image the kernel keeps with the frame shown, never by a render. In quiz
// mode there is no tooltip, and a name card over the view shows the structure a click revealed.

const HOVER_INTERVAL_MS = 60;
const TOOLTIP_OFFSET_PX = 14;

function make(tag, className, props = {}) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  return Object.assign(node, props);
}

export function createPicking({ model, sender, view, shownSeq }) {
  const tooltip = make("div", "sline-tooltip", { hidden: true });
  const card = make("div", "sline-card", { hidden: true });
  card.setAttribute("aria-live", "polite");
  view.append(tooltip, card);
  const hint = view.title;

  // where a pointer event lies: fractions of the view (what the kernel's id image is read at) and CSS pixels
  function where(e) {
    const r = view.getBoundingClientRect();
    const px = e.clientX - r.left,
      py = e.clientY - r.top;
    const clamp = (v) => Math.min(Math.max(v, 0), 1);
    return { x: clamp(px / (r.width || 1)), y: clamp(py / (r.height || 1)), px, py };
  }

  let pointer = null; // the newest position of a pointer over the view with no button pressed, or null
  let asking = false;
  let last = -Infinity;
  let timer = 0;
  let asked = null; // the position of the hover request on its way

  function hide() {
    tooltip.hidden = true;
    view.title = hint;
  }
  function show(name) {
    if (!name || !pointer || model.get("quiz")) return hide();
    tooltip.textContent = name;
    tooltip.hidden = false;
    view.title = ""; // the browser's own tooltip would cover it
    const w = view.clientWidth,
      h = view.clientHeight;
    const x = Math.min(pointer.px + TOOLTIP_OFFSET_PX, Math.max(w - tooltip.offsetWidth - 2, 0));
    const y =
      pointer.py + TOOLTIP_OFFSET_PX + tooltip.offsetHeight > h
        ? pointer.py - tooltip.offsetHeight - 4
        : pointer.py + TOOLTIP_OFFSET_PX;
    tooltip.style.left = `${x}px`;
    tooltip.style.top = `${Math.max(y, 0)}px`;
  }
  function ask() {
    if (asking || !pointer || model.get("quiz")) return;
    if (asked && asked.x === pointer.x && asked.y === pointer.y) return;
    const wait = last + HOVER_INTERVAL_MS - performance.now();
    if (wait > 0) {
      if (!timer)
        timer = setTimeout(() => {
          timer = 0;
          ask();
        }, wait);
      return;
    }
    asking = true;
    last = performance.now();
    asked = { x: pointer.x, y: pointer.y };
    sender.send("hover", { x: asked.x, y: asked.y, seq: shownSeq() }, (msg) => {
      asking = false;
      show(msg.type === "hover" ? msg.name : null);
      ask(); // the pointer moved on meanwhile
    });
  }

  function onHover(e) {
    if (e.buttons) return; // a drag: view.js has it
    pointer = where(e);
    ask();
  }
  function onLeave() {
    pointer = null;
    asked = null;
    hide();
  }
  function showCard() {
    const quiz = model.get("quiz"),
      name = model.get("selected");
    card.hidden = !quiz;
    card.classList.toggle("sline-card-revealed", quiz && name != null);
    card.textContent = name != null ? name : "Quiz: click a structure to see its name";
    if (quiz) hide();
  }

  view.addEventListener("pointermove", onHover);
  view.addEventListener("pointerleave", onLeave);
  model.on("change:selected", showCard);
  model.on("change:quiz", showCard);
  showCard();

  return {
    // a click at a pointer event's position: the kernel sets `selected` (None on empty space)
    click(e) {
      const p = where(e);
      sender.send("pick", { x: p.x, y: p.y, seq: shownSeq() });
    },
    // a drag began: no tooltip while the view turns (the next rest asks again)
    dragging() {
      pointer = null;
      asked = null;
      hide();
    },
    destroy() {
      clearTimeout(timer);
      view.removeEventListener("pointermove", onHover);
      view.removeEventListener("pointerleave", onLeave);
      model.off("change:selected", showCard);
      model.off("change:quiz", showCard);
    },
  };
}
