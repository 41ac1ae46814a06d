# Cable warehouse, unloading (thesis Sec. 1.5.4): the warehouse holds the EPLAN sample's
# cables as the filling plan put them; the UR5 with the 2FG7 adapter takes them out in
# wiring order and hands each to the wiring cell's delivery point. The wiring order is the
# CSV (production) order (an assumption: the thesis keeps the cables "in the same order in
# which they are produced ... for subsequent wiring"); a LIFO fill in production order
# cannot serve it, so this scenario plans the fill from it (app.fill_order:
# reverse_of_wiring: the Komax produces the list reversed, the unload pops the stack in CSV
# order). `ura sim warehouse_unload --json`: csv_order_servable, wiring_order_source,
# delivered_order, unload_order_matches_wiring_order (the order the cables were handed over:
# which cable the gripper closed on, from the arm's measured pose, against the CSV's).
name: warehouse_unload
description: UR5 + 2FG7 empties the cable warehouse in wiring (CSV) order (LIFO, fill planned from the wiring order).
time_step: 0.004
control_period: 0.004
duration: 115.0
log_period: 0.02
camera:
  position: [1.3, -0.6, 0.9]
  target: [0.3, 0.1, 0.15]
models:
  - model: ur5
    name: ur5
robots:
  - name: ur5
    control_mode: position
    q0: [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
app: !WarehouseUnload
  robot: ur5
  csv: ""
  max_cables: 0
  fill_order: reverse_of_wiring
