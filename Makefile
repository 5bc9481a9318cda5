# ETQMPC docking: one entry point for building, testing and running everything.
# `make demo` and `make test` are the two commands a new user needs (README.md).

CARGO ?= cargo
RELEASE_BIN := target/release/etqmpc

.PHONY: all build demo test lint rust-test clean

all: build

build:
	$(CARGO) build --release --workspace

demo: build
	$(RELEASE_BIN) plan --case 1

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

rust-test:
	$(CARGO) test --workspace

test: lint rust-test

clean:
	$(CARGO) clean
	rm -rf results
