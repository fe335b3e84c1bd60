"""How results are shown to people: display unit systems, rounding, readable labels
(``app.display.units``). SI stays inside; the CLI and other front ends convert here."""
