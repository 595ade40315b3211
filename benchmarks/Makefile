# Builds the benchmark harness (issue 7). Normally driven by `multiarm bench` /
# `python -m generator.bench`, which generates the C of the systems into $(BUILD)/gen first and
# passes the variables below; by hand:
#
#   make -C benchmarks BUILD=$PWD/benchmarks/build SYSTEMS="dual_puma560_rod ring2_puma560" \
#        PIN="lib hdr" PIN_PREFIX=.venv/lib/python3.11/site-packages/cmeel.prefix \
#        EIGEN_INC=/usr/include/eigen3 CONFIG=full
#
# Objects are cached in $(BUILD)/obj: the two Pinocchio translation units (about a minute each)
# are compiled once and rebuilt only when pin_terms.cpp, bench.h or the flags change.
#
# Variables:
#   BUILD       build folder (absolute); generated C in $(BUILD)/gen/<prefix>/
#   SYSTEMS     prefixes of the generated systems linked into the harness
#   PIN         Pinocchio builds to link: "lib" (libpinocchio_default, with
#               PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION), "hdr" (templates instantiated here at
#               $(OPT), in a shared object exporting only pinhdr_*), both, or empty (no C++ part)
#   PIN_PREFIX  the pin wheel's cmeel prefix (include/, lib/)
#   EIGEN_INC   Eigen 3 headers
#   OPT         optimisation flags of every C and C++ file (default -O3 -DNDEBUG)
#   CONFIG      suffix of the harness binary, bench_harness_$(CONFIG)
#   XSYSTEMS    systems of SYSTEMS that also have the expanded kernels of the structure
#               experiment ($(GEN)/<prefix>/<prefix>_x.c, written by bench.py)
#   KSETS       per-arm kernel sets $(GEN)/kernels/<set>.c (CasADi's C: pcg_* from
#               pin_codegen, gen_* from generator/bench/pin_codegen.py), linked in
#   CASADI_DIR  the casadi wheel's folder (include/, libcasadi.so), for pin_codegen
#   PINSTEP     systems of SYSTEMS that are twins <prefix>_pin of the step on Pinocchio's C++
#               API: their generated measure, control and control_dls renamed away (to
#               <name>_generated), bench_pin_step.c's linked in their place, and
#               libbench_pinstep.so (pin_step.cpp, needs PIN_PREFIX and EIGEN_INC)
#
# Target pin-codegen: $(BUILD)/pin_codegen, Pinocchio's templates on casadi::SX (a few minutes
# to compile, then cached; it depends on its sources only, not on OPT).

BUILD ?= $(CURDIR)/build
GEN ?= $(BUILD)/gen
OBJ := $(BUILD)/obj
SYSTEMS ?= dual_puma560_rod
PIN ?=
PIN_PREFIX ?=
EIGEN_INC ?= /usr/include/eigen3
OPT ?= -O3 -DNDEBUG
CONFIG ?= default
XSYSTEMS ?=
KSETS ?=
CASADI_DIR ?=
PINSTEP ?=
CC ?= cc
CXX ?= c++

SRC := $(CURDIR)
RUNTIME := $(abspath $(SRC)/../runtime_c)
# The runtime: every src/*.c (as generator.resources.runtime_sources), compiled per system into
# $(OBJ)/<prefix>_<source>.o, and the headers they read.
RUNTIME_SRCS = $(sort $(wildcard $(RUNTIME)/src/*.c))
RUNTIME_HDRS = $(RUNTIME)/include/multiarm_runtime.h $(wildcard $(RUNTIME)/src/*.h)
runtime_objs = $(patsubst $(RUNTIME)/src/%.c,$(OBJ)/$(1)_%.o,$(RUNTIME_SRCS))
CSTD := -std=c99
WARN := -Wall -Wextra
PIN_DEFS := -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
            -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12
PIN_CXXFLAGS := -std=c++17 $(OPT) $(PIN_DEFS) -I$(PIN_PREFIX)/include -isystem $(EIGEN_INC)

upper = $(shell echo $(1) | tr a-z A-Z)
# The glue object of a system, compiled with the structure experiment or without it.
glue_obj = $(OBJ)/$(1)_glue$(if $(filter $(1),$(XSYSTEMS)),_x).o

# Rebuild everything when the compilers or flags change.
FLAGS_STAMP := $(OBJ)/.flags
FLAGS_TEXT := $(CC) $(CXX) $(OPT) $(PIN_PREFIX) $(EIGEN_INC)
$(shell mkdir -p $(OBJ); echo '$(FLAGS_TEXT)' | cmp -s - $(FLAGS_STAMP) || \
        echo '$(FLAGS_TEXT)' > $(FLAGS_STAMP))

HARNESS := $(BUILD)/bench_harness_$(CONFIG)

.PHONY: all clean pin-codegen
all: $(HARNESS)

# ---- Pinocchio's own code generation: the generator program ----------------------------------
# It links libcasadi by an rpath into CASADI_DIR, so a cache built from another virtual
# environment (another path, another CasADi) is rebuilt rather than left unable to load.
CODEGEN_STAMP := $(OBJ)/.codegen
CODEGEN_TEXT := $(CXX) $(CASADI_DIR) $(PIN_PREFIX) $(EIGEN_INC)
$(shell mkdir -p $(OBJ); echo '$(CODEGEN_TEXT)' | cmp -s - $(CODEGEN_STAMP) || \
        echo '$(CODEGEN_TEXT)' > $(CODEGEN_STAMP))
PIN_CODEGEN := $(BUILD)/pin_codegen
pin-codegen: $(PIN_CODEGEN)
$(PIN_CODEGEN): $(SRC)/pin_codegen.cpp $(SRC)/pin_model.hpp $(CODEGEN_STAMP)
	$(CXX) -std=c++17 -O1 $(PIN_DEFS) -I$(PIN_PREFIX)/include -isystem $(EIGEN_INC) \
	  -isystem $(CASADI_DIR)/include $< -o $@ -L$(CASADI_DIR) -lcasadi \
	  -Wl,-rpath,$(CASADI_DIR)

# The step functions a twin <prefix>_pin replaces (bench_pin_step.c defines them).
pin_renames = $(foreach f,measure control control_dls,-D$(1)_$(f)=$(1)_$(f)_generated)

define SYSTEM_RULES
$(OBJ)/$(1).o: $(GEN)/$(1)/$(1).c $(GEN)/$(1)/$(1).h $(FLAGS_STAMP)
	$(CC) $(CSTD) $(OPT) $(if $(filter $(1),$(PINSTEP)),$(call pin_renames,$(1))) \
	  -c $(GEN)/$(1)/$(1).c -o $$@

$(call runtime_objs,$(1)): $(OBJ)/$(1)_%.o: $(RUNTIME)/src/%.c $(RUNTIME_HDRS) \
                          $(GEN)/$(1)/$(1).h $(FLAGS_STAMP)
	$(CC) $(CSTD) $(OPT) -DMULTIARM_PREFIX=$(1) -DMULTIARM_PREFIX_UPPER=$(call upper,$(1)) \
	  '-DMULTIARM_MODEL_HEADER="$(1).h"' -I$(GEN)/$(1) -I$(RUNTIME)/include -c $$< -o $$@

$(call glue_obj,$(1)): $(SRC)/bench_system.c $(SRC)/bench.h $(RUNTIME)/include/multiarm_runtime.h \
                   $(GEN)/$(1)/$(1).h $(FLAGS_STAMP) \
                   $(if $(filter $(1),$(XSYSTEMS)),$(GEN)/$(1)/$(1)_x.h)
	$(CC) -std=gnu99 $(WARN) $(OPT) -DMULTIARM_PREFIX=$(1) \
	  -DMULTIARM_PREFIX_UPPER=$(call upper,$(1)) '-DMULTIARM_MODEL_HEADER="$(1).h"' \
	  $(if $(filter $(1),$(XSYSTEMS)),-DBENCH_EXPANDED '-DMULTIARM_X_HEADER="$(1)_x.h"') \
	  -I$(GEN)/$(1) -I$(RUNTIME)/include -I$(SRC) -c $(SRC)/bench_system.c -o $$@

$(OBJ)/$(1)_x.o: $(GEN)/$(1)/$(1)_x.c $(FLAGS_STAMP)
	$(CC) $(CSTD) $(OPT) -c $(GEN)/$(1)/$(1)_x.c -o $$@
endef

$(foreach s,$(SYSTEMS),$(eval $(call SYSTEM_RULES,$(s))))

# ---- the step on Pinocchio's C++ API: the per-twin glue and the shared Pinocchio part --------
define PINSTEP_RULES
$(OBJ)/$(1)_pinstep.o: $(SRC)/bench_pin_step.c $(SRC)/bench.h \
                       $(RUNTIME)/include/multiarm_runtime.h $(GEN)/$(1)/$(1).h $(FLAGS_STAMP)
	$(CC) $(CSTD) $(WARN) $(OPT) -DMULTIARM_PREFIX=$(1) \
	  -DMULTIARM_PREFIX_UPPER=$(call upper,$(1)) '-DMULTIARM_MODEL_HEADER="$(1).h"' \
	  -I$(GEN)/$(1) -I$(RUNTIME)/include -I$(SRC) -c $(SRC)/bench_pin_step.c -o $$@
endef

$(foreach s,$(PINSTEP),$(eval $(call PINSTEP_RULES,$(s))))

$(OBJ)/pin_step.o: $(SRC)/pin_step.cpp $(SRC)/pin_model.hpp $(SRC)/bench.h $(FLAGS_STAMP)
	$(CXX) $(PIN_CXXFLAGS) -fPIC -fvisibility=hidden -fvisibility-inlines-hidden -c $< -o $@

$(BUILD)/libbench_pinstep.so: $(OBJ)/pin_step.o $(SRC)/pinstep.map
	$(CXX) -shared -o $@ $< -Wl,--version-script=$(SRC)/pinstep.map \
	  -L$(PIN_PREFIX)/lib -lpinocchio_default -Wl,-rpath,$(PIN_PREFIX)/lib

# ---- per-arm kernel sets emitted by CasADi ---------------------------------------------------
define KSET_RULES
$(OBJ)/kset_$(1).o: $(GEN)/kernels/$(1).c $(FLAGS_STAMP)
	$(CC) $(CSTD) $(OPT) -c $$< -o $$@

$(OBJ)/kset_$(1)_glue.o: $(SRC)/bench_kernels.c $(SRC)/bench.h $(GEN)/kernels/$(1).h $(FLAGS_STAMP)
	$(CC) -std=gnu99 $(WARN) $(OPT) -DBENCH_KSET=$(1) '-DBENCH_KSET_HEADER="$(1).h"' \
	  -I$(GEN)/kernels -I$(SRC) -c $(SRC)/bench_kernels.c -o $$@
endef

$(foreach k,$(KSETS),$(eval $(call KSET_RULES,$(k))))

SYSTEM_OBJS := $(foreach s,$(SYSTEMS),$(OBJ)/$(s).o $(call runtime_objs,$(s)) $(call glue_obj,$(s))) \
               $(foreach s,$(XSYSTEMS),$(OBJ)/$(s)_x.o) \
               $(foreach k,$(KSETS),$(OBJ)/kset_$(k).o $(OBJ)/kset_$(k)_glue.o)

# ---- Pinocchio C++ ---------------------------------------------------------------------------
$(OBJ)/pin_lib.o: $(SRC)/pin_terms.cpp $(SRC)/pin_model.hpp $(SRC)/bench.h $(FLAGS_STAMP)
	$(CXX) $(PIN_CXXFLAGS) -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -c $< -o $@

$(OBJ)/pin_hdr.o: $(SRC)/pin_terms.cpp $(SRC)/pin_model.hpp $(SRC)/bench.h $(FLAGS_STAMP)
	$(CXX) $(PIN_CXXFLAGS) -DPIN_HDR -fPIC -fvisibility=hidden -fvisibility-inlines-hidden \
	  -c $< -o $@

$(BUILD)/libbench_pinhdr.so: $(OBJ)/pin_hdr.o $(SRC)/pinhdr.map
	$(CXX) -shared -o $@ $< -Wl,--version-script=$(SRC)/pinhdr.map \
	  -L$(PIN_PREFIX)/lib -lpinocchio_default -Wl,-rpath,$(PIN_PREFIX)/lib

HARNESS_DEFS :=
LINK_PIN :=
PIN_DEPS :=
ifneq ($(PINSTEP),)
SYSTEM_OBJS += $(foreach s,$(PINSTEP),$(OBJ)/$(s)_pinstep.o)
PIN_DEPS += $(BUILD)/libbench_pinstep.so
LINK_PIN += $(BUILD)/libbench_pinstep.so -Wl,-rpath,$(BUILD)
endif
ifneq ($(filter lib,$(PIN)),)
HARNESS_DEFS += -DBENCH_WITH_PINLIB
PIN_DEPS += $(OBJ)/pin_lib.o
LINK_PIN += $(OBJ)/pin_lib.o -L$(PIN_PREFIX)/lib -lpinocchio_default -Wl,-rpath,$(PIN_PREFIX)/lib
endif
ifneq ($(filter hdr,$(PIN)),)
HARNESS_DEFS += -DBENCH_WITH_PINHDR
PIN_DEPS += $(BUILD)/libbench_pinhdr.so
LINK_PIN += $(BUILD)/libbench_pinhdr.so -Wl,-rpath,$(BUILD)
endif

# ---- harness ---------------------------------------------------------------------------------
$(OBJ)/harness_$(CONFIG).o: $(SRC)/harness.cpp $(SRC)/bench.h $(FLAGS_STAMP)
	$(CXX) -std=c++17 $(WARN) $(OPT) $(HARNESS_DEFS) -I$(SRC) -c $< -o $@

# Always relinked (cheap): the set of systems and Pinocchio builds is a make variable.
.PHONY: $(HARNESS)
$(HARNESS): $(OBJ)/harness_$(CONFIG).o $(SYSTEM_OBJS) $(PIN_DEPS)
	$(CXX) -o $@ $(OBJ)/harness_$(CONFIG).o $(SYSTEM_OBJS) $(LINK_PIN) -lm

clean:
	rm -rf $(BUILD)
