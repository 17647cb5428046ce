# lm629/: see DESIGN.md "Layout".
