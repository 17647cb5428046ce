# tools/: see DESIGN.md "Layout".
