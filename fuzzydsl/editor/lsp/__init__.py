"""`fuzzydsl lsp`: a Language Server Protocol server for .fz models (needs `.[lsp]`).

The stages it reuses are the compiler's own: `positions` maps offsets to LSP's UTF-16
positions under `lines.LINE_BREAK`, `analysis` runs the loader and checks with the open
documents' texts, `index` finds what a name under the cursor is, `features` answers the
requests from those, and `server` wires them to pygls. Only `server` imports pygls.
"""
