// The page's header (root: #site-header): whether the server answers (and its version),
// the access-token form when the server asks for one, and the viewer link.

import { submitToken } from "../actions.js";
import { changed, subscribe } from "../store.js";

export function mountHeader(root) {
  const q = (id) => root.querySelector(`#${id}`);
  q("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    submitToken(q("token-input").value);
  });
  subscribe((s, p) => {
    if (changed(s, p, (x) => x, "server")) {
      const node = q("server-status");
      const { ok, text, version } = s.server;
      node.classList.toggle("bad", ok === false);
      node.textContent = ok === null ? text : ok ? `server ok${version ? ` · v${version}` : ""}` : text;
    }
    if (changed(s, p, (x) => x, "tokenNeeded")) {
      q("token-bar").hidden = !s.tokenNeeded;
      if (s.tokenNeeded) q("token-input").focus();
    }
    if (changed(s, p, (x) => x, "viewer") && s.viewer.enabled) {
      q("viewer-link").href = s.viewer.url;
      q("viewer-link").target = "_blank";
    }
  });
}
