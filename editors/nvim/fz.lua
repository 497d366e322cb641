-- fuzzydsl for Neovim (0.10 or newer): put this in your config, e.g. ~/.config/nvim/init.lua
-- or ~/.config/nvim/plugin/fz.lua. Needs `fuzzydsl lsp` on the PATH
-- (pip install 'fuzzydsl[lsp]'); else change `cmd` to your venv's python -m fuzzydsl lsp.

vim.filetype.add({ extension = { fz = "fz" } })

vim.api.nvim_create_autocmd("FileType", {
  pattern = "fz",
  callback = function(args)
    vim.bo[args.buf].commentstring = "# %s"
    vim.lsp.start({
      name = "fuzzydsl",
      cmd = { "fuzzydsl", "lsp" },
      root_dir = vim.fs.root(args.buf, { ".git", "pyproject.toml" })
        or vim.fs.dirname(vim.api.nvim_buf_get_name(args.buf)),
    })
    vim.lsp.inlay_hint.enable(true, { bufnr = args.buf })  -- constants' values in tables
  end,
})
