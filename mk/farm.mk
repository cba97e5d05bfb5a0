# Render farm layer of Makefile.shots (README "Render farm"), included after its variables.
#
#   make -f Makefile.shots FARM=slurm [SHARDS=N] [FARM_WAIT=0] ...
#
# runs the same shot as Slurm jobs: each step's job starts after the jobs of its
# prerequisites (afterok), a frame's transport is an array job of SHARDS row shards and a
# merge job after it. Without FARM nothing here changes a command line.
#
# How a make with FARM=slurm runs (three passes of Makefile.shots):
#   driver  (this make)       submits through a sub-make, waits for its jobs, checks
#   FARM_STAGE=submit         every step's recipe submits its job and returns; make takes
#                             the target as made, so its dependents submit too, after it
#   FARM_STAGE=check          after the jobs: a plain make of the same goals, which must
#                             find everything made (a step left to run is an error)
# FARM_WAIT=0 stops after the submit pass and prints the job ids; running the same command
# again (with or without FARM_WAIT=0) submits only what is neither made nor queued, and
# waits for what is queued.
#
# The hooks a recipe uses (each expands to nothing without FARM, so the command is the
# local one unchanged):
#   $(call RUN_STEP,STEP) TOOL ... -o $@     a step: one job making $@ (STEP names its
#                                            resource requests below and its log)
#   $(call RUN_ROWS,STEP) precompute-transport ... -o $@
#                                            a transport: SHARDS row shards and the merge
#                                            (without FARM too, when SHARDS > 1)
#   @$(AFTER_JOBS) CMD                       a line that reads finished outputs (a listing):
#                                            skipped while jobs are being submitted

FARM           ?=
FARM_WAIT      ?= 1
SHARDS         ?= 1
FARM_PARTITION ?=
FARM_SBATCH    ?=
FARM_CPUS      ?= 1
FARM_POLL      ?= 1
FARM_DIR        = $(SHOT)/farm
FARM_SCRIPTS    = scripts/farm
FARM_MAKEFILE  := $(firstword $(MAKEFILE_LIST))

ifneq ($(filter-out slurm,$(FARM)),)
$(error FARM=$(FARM): the farm layer knows Slurm only (FARM=slurm))
endif

# ---- Requests per step: memory in MiB, time in minutes, CPUs; each can be set on the
# command line (make FARM_MEM_transport=8000 ...). The estimates follow the README's
# figures: a transport holds 16 bytes per kept coefficient (peak 1.85 GiB for room
# 320x240 at K = 1024, 2.04 GiB at 640x480, K = 256) and computes 45.8 M pairs/s on two
# cores; the path tracer takes 7 s for 320x240 at 64 spp with an edit on two cores.
# Time limits are three times the estimate plus 10 minutes.
farm_calc       = $(shell echo $$(( $(1) )))
FARM_PIXELS     = $(call farm_calc,$(subst x,*,$(RES)))
FARM_K          = $(if $(filter 0,$(KEEP)),$(GATHER),$(KEEP))
FARM_SHARD_ROWS = $(call farm_calc,($(FARM_PIXELS) + $(SHARDS) - 1) / $(SHARDS))
FARM_CPUS_default   ?= $(FARM_CPUS)
FARM_MEM_default    ?= 2048
FARM_TIME_default   ?= 30
FARM_CPUS_gather    ?= $(FARM_CPUS)
FARM_MEM_gather     ?= 1024
FARM_TIME_gather    ?= 15
FARM_CPUS_transport ?= $(FARM_CPUS)
FARM_MEM_transport  ?= $(call farm_calc,$(FARM_SHARD_ROWS) * $(FARM_K) * 24 / 1048576 + 512)
FARM_TIME_transport ?= $(call farm_calc,3 * $(FARM_SHARD_ROWS) * $(GATHER) / (22000000 * 60 * $(FARM_CPUS_transport)) + 10)
FARM_CPUS_merge     ?= 1
FARM_MEM_merge      ?= $(call farm_calc,$(FARM_PIXELS) * $(FARM_K) * 32 / 1048576 + 512)
FARM_TIME_merge     ?= 15
FARM_CPUS_edit      ?= $(FARM_CPUS)
FARM_MEM_edit       ?= $(call farm_calc,$(FARM_PIXELS) * $(FARM_K) * 48 / 1048576 + 1024)
FARM_TIME_edit      ?= 30
FARM_CPUS_compress  ?= $(FARM_CPUS)
FARM_MEM_compress   ?= 2048
FARM_TIME_compress  ?= 15
FARM_CPUS_relight   ?= $(FARM_CPUS)
FARM_MEM_relight    ?= $(call farm_calc,$(FARM_PIXELS) * $(FARM_K) * 16 / 1048576 + 1024)
FARM_TIME_relight   ?= 15
FARM_CPUS_render    ?= $(FARM_CPUS)
FARM_MEM_render     ?= 2048
FARM_TIME_render    ?= $(call farm_calc,3 * $(FARM_PIXELS) * $(SPP) * 3 / (1000000 * 60 * $(FARM_CPUS_render)) + 10)

FARM_ROWS_ARGS = $(1) $@ $(FARM_PIXELS) $(SHARDS) "$^" --

ifeq ($(FARM),)
# ---- Local: the recipes' own commands; row shards one after another when SHARDS > 1.
RUN_STEP   =
RUN_ROWS   = $(if $(filter-out 0 1,$(SHARDS)),FARM_DIR=$(FARM_DIR) FARM_SHOT=$(SHOT) $(FARM_SCRIPTS)/rows.sh $(FARM_ROWS_ARGS))
AFTER_JOBS =

else ifeq ($(FARM_STAGE),)
# ---- The driver: Makefile.shots leaves its rules out (FARM_DRIVER) and every goal is this.
FARM_DRIVER   := 1
FARM_GOALS    := $(or $(MAKECMDGOALS),all)
FARM_RUN_FILE := $(FARM_DIR)/runs/$(shell date -u +%Y%m%dT%H%M%S)-$(shell echo $$PPID).jobs
.PHONY: $(FARM_GOALS) farm-driver
$(FARM_GOALS): farm-driver ; @:
farm-driver:
	@mkdir -p $(dir $(FARM_RUN_FILE)) && : > $(FARM_RUN_FILE)
	@$(MAKE) --no-print-directory -f $(FARM_MAKEFILE) FARM_STAGE=submit FARM_RUN=$(FARM_RUN_FILE) $(MAKECMDGOALS)
ifeq ($(FARM_WAIT),0)
	@echo "farm: queued: $$(sort -u $(FARM_RUN_FILE) | paste -sd' ' -)"
	@echo "farm: $(FARM_SCRIPTS)/wait.sh $(FARM_RUN_FILE) waits for them; the same make command submits what is missing and waits"
else
	@$(FARM_SCRIPTS)/wait.sh $(FARM_RUN_FILE) || { echo "farm: the same make command submits what is missing" >&2; exit 1; }
	@$(MAKE) --no-print-directory -f $(FARM_MAKEFILE) FARM_STAGE=check $(MAKECMDGOALS)
endif

else ifeq ($(FARM_STAGE),submit)
# ---- Submit pass: steps become jobs.
RUN_STEP   = $(FARM_SCRIPTS)/submit.sh $(1) $@ "$^" --
RUN_ROWS   = $(FARM_SCRIPTS)/rows.sh $(FARM_ROWS_ARGS)
AFTER_JOBS = :
export FARM_STAGE FARM_RUN FARM_DIR FARM_PARTITION FARM_SBATCH
export FARM_SHOT = $(SHOT)
# The requests, computed once here: exported recursive variables would be expanded (a shell
# each) for every recipe line.
FARM_REQUESTS := $(filter FARM_MEM_% FARM_TIME_% FARM_CPUS_%,$(.VARIABLES))
$(foreach v,$(FARM_REQUESTS),$(eval $(v) := $($(v))))
export $(FARM_REQUESTS)

else ifeq ($(FARM_STAGE),check)
# ---- Check pass: nothing may be left to make.
RUN_STEP   = $(FARM_SCRIPTS)/missing.sh $@ --
RUN_ROWS   = $(FARM_SCRIPTS)/missing.sh $@ --
AFTER_JOBS =
export FARM_DIR

else
$(error FARM_STAGE=$(FARM_STAGE) is set by mk/farm.mk only)
endif
