// The custom messages between the front end and the kernel: each carries one of these as its `type`
// (the same list is MESSAGES in src/sline_widget/widget.py; tests/test_widget.py checks they agree).
// front end → kernel: orbit, zoom, pan, fit, camera, view, style, resize, ack, export, pick, hover, and batch
// (several of these as `parts`); kernel → front end: export, pick, hover, error.
export const MESSAGES = [
  "orbit",
  "zoom",
  "pan",
  "fit",
  "camera",
  "view",
  "style",
  "resize",
  "ack",
  "export",
  "pick",
  "hover",
  "batch",
  "error",
];

// One sender per view: ids for replies and latency, the view's name so replies find their way back.
export function makeSender(model) {
  const view = Math.random().toString(36).slice(2, 10);
  const replies = new Map();
  const errorListeners = [];
  let next = 1;
  function send(type, content = {}, onReply) {
    if (!MESSAGES.includes(type)) throw new Error(`sline-widget: no message type ${type}`);
    const id = next++;
    if (onReply) replies.set(id, onReply);
    model.send({ type, id, view, ...content });
    return id;
  }
  function receive(msg, buffers) {
    if (!msg || msg.view !== view) return;
    if (msg.type === "error") for (const f of errorListeners) f(msg);
    const done = replies.get(msg.id);
    if (done) {
      replies.delete(msg.id);
      done(msg, buffers || []);
    }
  }
  model.on("msg:custom", receive);
  return {
    view,
    send,
    onError: (f) => errorListeners.push(f),
    close: () => model.off("msg:custom", receive),
  };
}
