// The viewer of a page without a kernel, inlined as a classic script beside the ring it turns (`save_html`, and
// the HTML of a widget's output, which nbconvert shows where no widget manager runs).
import { attachPage } from "./offline.js";

attachPage(document.currentScript?.parentElement);
