// The front end (anywidget): the view with the frames the kernel renders, beside the panel of structures.
import { createOfflineLayer } from "./offline.js";
import { createPanel } from "./panel.js";
import { makeSender } from "./protocol.js";
import { createView } from "./view.js";

// The panel stays beside the view, which narrows for it, while the cell is at least this wide; in a narrower
// cell it goes under the view.
const BESIDE_MIN_WIDTH = 600;

function render({ model, el }) {
  el.classList.add("sline-widget");
  const sender = makeSender(model);
  const view = createView({ model, sender });
  const panel = createPanel({ model, sender, showMessage: view.showMessage });
  const offline = createOfflineLayer({ model, sender, view: view.element });
  el.append(view.element, panel.element);
  const layout = new ResizeObserver(() => el.classList.toggle("sline-beside", el.clientWidth >= BESIDE_MIN_WIDTH));
  layout.observe(el);
  return () => {
    layout.disconnect();
    view.destroy();
    panel.destroy();
    offline.destroy();
    sender.close();
    el.replaceChildren();
  };
}

export default { render };
