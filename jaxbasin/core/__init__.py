"""The framework's foundation, imported by every other layer and importing none of them:
status codes, the hybrid-system interface and parameter validators (``system``), grids of
cells (``grid``), pytree dataclasses (``pytree``), fast float32 trigonometry
(``fastmath``), fusion barriers (``fusion``) and JSON I/O (``jsonio``)."""
