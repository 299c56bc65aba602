// The front end (anywidget): the view with the frames the kernel renders, beside the panel of structures.
import { createPanel } from "./panel.js";
import { makeSender } from "./protocol.js";
import { createView } from "./view.js";

function render({ model, el }) {
  el.classList.add("sline-widget");
  const sender = makeSender(model);
  const view = createView({ model, sender });
  const panel = createPanel({ model, sender, showMessage: view.showMessage });
  el.append(view.element, panel.element);
  return () => {
    view.destroy();
    panel.destroy();
    sender.close();
    el.replaceChildren();
  };
}

export default { render };
