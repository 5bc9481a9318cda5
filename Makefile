# ETQMPC docking: one entry point for building, testing and running everything.
# `make demo` and `make test` are the two commands a new user needs (README.md).

CARGO ?= cargo
RELEASE_BIN := target/release/etqmpc

# FMUs packed by `make fmu` into target/fmu/<id>.fmu; each is a cdylib crate built
# with fmi2::export_fmi2!. Adding the controller FMU: append `etqmpc` here.
FMUS := uuv_plant
# Built beside them for the importer tests only (not packed).
FMU_FIXTURES := panic_fixture

.PHONY: all build demo test lint rust-test fmu clean

all: build

build:
	$(CARGO) build --release --workspace

demo: build
	$(RELEASE_BIN) plan --case 1

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

# Release cdylibs and the packer, then one archive per FMU.
fmu:
	$(CARGO) build --release $(addprefix -p ,$(FMUS) $(FMU_FIXTURES)) -p fmu-pack
	$(foreach id,$(FMUS),target/release/fmu-pack $(id) target &&) true

# The importer tests in fmu/tests load the packed target/fmu/*.fmu.
rust-test: fmu
	$(CARGO) test --workspace

test: lint rust-test

clean:
	$(CARGO) clean
	rm -rf results
