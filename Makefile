# dualarm: `make install`, `make test`, `make demo`, `make bench`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: install test demo bench objects clean

# After the install: the IK and sphere-screen kernels compiled ahead of time (about 20 s of CPU once, then only when
# robot/_ik_kernel.py or robot/_sphere_kernel.py changes; without a C compiler numba's JIT serves, ~0.5 s slower per command), and
# the package's bytecode written (with PYTHONDONTWRITEBYTECODE set, every command compiled ~15k lines).
install: $(BIN)/dualarm
	@$(BIN)/python -m dualarm_cli.robot.aot || true
	@$(BIN)/python -m compileall -q dualarm_cli

$(BIN)/dualarm: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -e '.[test,view]'
	@touch $@

test: install
	$(BIN)/python -m pytest -n auto --dist loadfile

# The demo: an L-bracket lying where only the right arm reaches (table, y = -0.7) goes into the
# tray, which only the left arm reaches, by a handover. Databases are rebuilt only when their
# mesh, the robot description or the database schema is newer than they are. The plan takes about
# 8.3 s on 2 idle cores with the clearance margins (6.3 s of it motions), close to the default
# 10 s limit: the demo gives it 30 s so that a slower or busier machine still gets the whole plan. The plan (about
# 11,000 lines of JSON) goes to databases/demo_plan.json; the terminal gets check's summary of it.
DEMO_PART := l_bracket
DEMO_START := 0.7,-0.7,-0.1499,0,0,0,1
DEMO_TRAY := 0.65,0.65,-0.18,0,0,0,1   # the tray's pose in scenes/demo.toml (plan-place takes it by --fixture tray)
DB_DEPS := robots/baxter.toml dualarm_cli/db/schema.py

databases/%_env.h5: objects/fixtures/%.stl dualarm_cli/db/schema.py | install
	$(BIN)/dualarm build-db --environment $< --out $@

databases/%.h5: objects/%.stl $(DB_DEPS) | install
	$(BIN)/dualarm build-db --object $< --robot baxter --out $@

demo: install databases/$(DEMO_PART).h5 databases/tray_env.h5
	$(BIN)/dualarm plan-place --object-db databases/$(DEMO_PART).h5 --env-db databases/tray_env.h5 \
		--scene scenes/demo.toml --fixture tray --point 0,0,0.01 --top 1 \
	| tee databases/demo_place.jsonl \
	| $(BIN)/dualarm plan-pickplace --object-db databases/$(DEMO_PART).h5 --scene scenes/demo.toml \
		--start $(DEMO_START) --goal - --time-limit 30 --pretty > databases/demo_plan.json
	$(BIN)/dualarm check databases/demo_plan.json --scene scenes/demo.toml --summary
	$(BIN)/dualarm show databases/demo_plan.json --out databases/demo_plan.png --glb databases/demo_plan.glb
	$(BIN)/dualarm show databases/$(DEMO_PART).h5 --grasps both --out databases/$(DEMO_PART)_clusters.png
	$(BIN)/dualarm show --placements databases/demo_place.jsonl --object-db databases/$(DEMO_PART).h5 \
		--env-db databases/tray_env.h5 --env-pose $(DEMO_TRAY) --out databases/demo_place.png
	@echo "Pictures: databases/demo_plan.png, databases/$(DEMO_PART)_clusters.png, databases/demo_place.png; 3D scene: databases/demo_plan.glb"

bench: install
	@for script in bench/*.py; do echo "== $$script"; $(BIN)/python $$script || exit 1; done

objects: install
	$(BIN)/python objects/make_objects.py

clean:
	rm -rf $(VENV) databases/*.h5 .pytest_cache
