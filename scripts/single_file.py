#!/usr/bin/env python3
"""Builds dist/rlg-sfc.html: the whole app in one file (styles, script, the
generated bindings and the wasm module as base64), with no external
references, that works when opened straight from disk (file://).

The page's Content-Security-Policy stays strict: the inline script and
style are allowed by their SHA-256 hashes, not by 'unsafe-inline'.
"""
import base64
import gzip
import hashlib
import re
import sys
from pathlib import Path

root = Path(__file__).resolve().parent.parent
dist = root / "dist"
html = (root / "index.html").read_text(encoding="utf-8")
css = (root / "www" / "style.css").read_text(encoding="utf-8")
app = (root / "www" / "app.js").read_text(encoding="utf-8")
engine = (root / "www" / "engine.js").read_text(encoding="utf-8")
protocol = (root / "www" / "protocol.js").read_text(encoding="utf-8")
glue = (root / "www" / "pkg" / "rlg_sfc.js").read_text(encoding="utf-8")
wasm = (root / "www" / "pkg" / "rlg_sfc_bg.wasm").read_bytes()  # the run view's module

# The bindings, the protocol, the engine and the app become one module: imports between
# them turn into plain declarations. From file:// the app runs the engine on
# its own thread (a module worker needs an http origin).
def drop_import(text, line, replacement, what):
    if line not in text:
        sys.exit("single_file.py: %s no longer imports as expected: %s" % (what, line))
    return text.replace(line, replacement)


engine = drop_import(engine, "import init, { Session } from './pkg/rlg_sfc.js';", "const init = __wbg_init;", "www/engine.js")
engine = drop_import(engine, "import { checked, fromEngine, toEngine } from './protocol.js';", "", "www/engine.js")
engine = re.sub(r"^export function ", "function ", engine, flags=re.M)
protocol = re.sub(r"^export (const|function) ", r"\1 ", protocol, flags=re.M)
if re.search(r"^export ", protocol, flags=re.M):
    sys.exit("single_file.py: unexpected export left in www/protocol.js")
app = drop_import(app, "import { createEngine } from './engine.js';", "", "www/app.js")
app = drop_import(app, "import { checked, fromEngine, isCampaignManifest, toEngine } from './protocol.js';", "", "www/app.js")
glue = re.sub(r"^export \{[^}]*\};?\s*$", "", glue, flags=re.M)
glue = re.sub(r"^export default [^;]+;\s*$", "", glue, flags=re.M)
glue = re.sub(r"^export (class|function|const|let|async function) ", r"\1 ", glue, flags=re.M)
if re.search(r"^export ", glue, flags=re.M):
    sys.exit("single_file.py: unexpected export left in the bindings")
# The bindings would fetch the wasm relative to import.meta.url when called
# without a module; the app passes the inline bytes instead.
# The module is stored gzipped (a third of its size) and inflated by the
# browser's own DecompressionStream: rlgSfcWasm is a promise of its bytes.
boot = (
    "globalThis.rlgSfcWasm = new Response(new Blob([Uint8Array.from(atob(\"%s\"), (c) => c.charCodeAt(0))])"
    ".stream().pipeThrough(new DecompressionStream('gzip'))).arrayBuffer();"
    % base64.b64encode(gzip.compress(wasm, 9, mtime=0)).decode("ascii")
)
module = glue + "\n" + protocol + "\n" + engine + "\n" + app


def sha256(text):
    return "'sha256-%s'" % base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii")


csp = (
    "default-src 'none'; script-src %s %s 'wasm-unsafe-eval'; style-src %s; img-src data: blob:; "
    "object-src 'none'; base-uri 'none'; form-action 'none'" % (sha256(boot), sha256(module), sha256(css))
)
html = re.sub(r'<meta http-equiv="Content-Security-Policy" content="[^"]*">',
              '<meta http-equiv="Content-Security-Policy" content="%s">' % csp, html)
html = html.replace('<link rel="stylesheet" href="www/style.css">', "<style>%s</style>" % css)
# The campaign view needs a module worker (an http origin): not in the single file.
html = drop_import(html, '<script type="module" src="www/campaign.js"></script>', "", "index.html")
html = html.replace('<script type="module" src="www/app.js"></script>',
                    "<script>%s</script>\n<script type=\"module\">%s</script>" % (boot, module))
if re.search(r'(src|href)="(?!data:)[^"#]', html):
    sys.exit("single_file.py: an external reference is left in the page")
out = dist / "rlg-sfc.html"
out.write_text(html, encoding="utf-8")
print("single file: %s (%d bytes)" % (out.relative_to(root), out.stat().st_size))
