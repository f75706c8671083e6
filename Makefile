# ujstab — a newcomer needs two targets: `make demo` (set up + run the bundled example) and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup demo test test-heavy bench bench-cluster figures golden reference mutants clean

# editable_mode=compat: the editable install is a plain path in a .pth file. setuptools' default
# for this flat layout is an import hook that site.py loads at every start-up (30-60 ms here,
# 2/3 of the start-up before ujstab's code runs, while Ctrl-C still gives Python's own
# traceback: docs/theory.md §14.3).
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e '.[test]' --config-settings editable_mode=compat
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)            ## set up, then run the main job: the seed's Fig. 2 chart
	$(BIN)/ujstab frequencies
	$(BIN)/ujstab sweep configs/fig2.toml --out outputs
	@echo "chart: outputs/fig2.png   tables: outputs/fig2_grid.csv, outputs/fig2_zones.csv"

test: $(STAMP)            ## lint (ruff), then run the whole test suite, one process per core
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n auto --dist loadfile

test-heavy: $(STAMP)      ## fault injection on real clusters: killed workers, lost scheduler, signals (~2 min)
	$(BIN)/python -m pytest -q -m heavy

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache

bench: $(STAMP)           ## speed figures of the README (several minutes, plus about 5 for the converged damped chart at 200 x 100)
	$(BIN)/python benchmarks/bench.py

bench-cluster: $(STAMP)   ## joblib vs Dask LocalCluster throughput of "Running on a cluster" (~2 min)
	$(BIN)/python benchmarks/cluster.py

FIGURES := fig2 fig3a fig3b fig4a fig4b damped truck_two_joint truck_two_joint_phasing \
           truck_two_joint_phasing_torque \
           fig2_torque truck_driveshaft_torque fig2_converged damped_converged \
           damped_converged_torque

figures: $(STAMP)         ## reproduce the seed's Tables I-II and Figs. 2-4 into outputs/ (~30 min, mostly the converged charts)
	$(BIN)/ujstab frequencies --out outputs
	for f in $(FIGURES); do $(BIN)/ujstab sweep configs/$$f.toml --out outputs || exit 1; done
	$(BIN)/ujstab compare configs/fig2.toml --grid 200x100 --out outputs
	for f in fig2_converged damped_converged; do $(BIN)/ujstab converge configs/$$f.toml \
	    --elements 1,2,4,10 --grid 40x20 --out outputs || exit 1; done
	$(BIN)/ujstab study configs/study_damping.toml --out outputs

golden: $(STAMP)          ## regenerate tests/data/ golden grids; review the diff before committing
	$(BIN)/python tests/make_golden.py

reference: $(STAMP)       ## regenerate tests/data/reference_*.csv from tests/reference.py alone (~30 s)
	$(BIN)/python tests/make_reference.py

mutants: $(STAMP)         ## plant each bug of tools/mutants.toml in a temporary copy; all must be caught (~15 min)
	$(BIN)/python tools/mutants.py
