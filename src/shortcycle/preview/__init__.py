"""ZMP preview control on the cart-table model (paper Sec. 3, eqs. 1-8)."""

from shortcycle.preview.controller import PreviewController, PreviewResult
from shortcycle.preview.gains import PreviewGains, solve_preview_gains
from shortcycle.preview.model import cart_table_matrices, error_system_matrices
from shortcycle.preview.table import GainTable, load_gain_table

__all__ = [
    "GainTable",
    "PreviewController",
    "PreviewGains",
    "PreviewResult",
    "cart_table_matrices",
    "error_system_matrices",
    "load_gain_table",
    "solve_preview_gains",
]
