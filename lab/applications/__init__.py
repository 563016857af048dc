"""The proposal's applications run in their worlds (T-ball, box tumbling, the travelling
salesman, table wiping): each module is a study driver, ``python -m lab.applications.<name>``."""
