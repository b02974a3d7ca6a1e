#!/usr/bin/env bash
# Device calls of issues 16 and 20 on one card: the suite's CUDA cases and the CUDA pins written anew at the defaults
# (tests), the one engine against the tree before it (dd4669b, copied into _base/: warp_lattice/, kernels/, scenes/,
# bench/{step,converge,kernel_times}.py; excluded from git, carry it) and the paces' complete runs (bench).
# Parts as in bench/device_round10.sh's header (gpu-warp-parts.sh with WITH_USD=1, WARP_VERSION=1.20.1 and the EXTRA
# wheels scipy pytest pluggy iniconfig packaging hypothesis attrs sortedcontainers networkx charset-normalizer rich
# markdown-it-py mdurl pygments manifold3d; .wgpu_clang/warp-clang.so.xz); calls, back to back:
#   carry .wgpu_a: rm -rf ~/wcache && mkdir -p ~/wcache && cp .wgpu_a/p ~/wcache/a
#   carry .wgpu_b ...: cp .wgpu_b/p ~/wcache/b   (each middle part)
#   carry the last part, .wgpu_clang: LAST=.wgpu_X bash bench/device_round14.sh tests
#   carry _base: bash bench/device_round14.sh step,pace,pop
# (Or the parts without usd-core, WITH_USD=0 EXTRA=manifold3d, three of them, and usd-core's wheel carried in .whl for
# the tests: the machine's image has numpy, scipy, pytest, hypothesis, rich and networkx already.)
# Modes:
#   tests  the suite's CUDA cases in G parallel pytest processes (a file each in turn; one kernel cache each; FILES:
#          a space-separated list of test files instead of all), and beside them bench/reference_runs.py --device cuda
#          at the defaults (the new pins; TR=0 skips them); logs joined in tests.log
#   step   bench/step.py of both trees at SZ sizes (one card, one call): the stepper's iteration
#   pace   complete runs (bench/converge.py): the tree before and this one at the thesis pace (100, 10,000 nodes), and
#          this one at the thesis pace and at the spacing pace with the three options (S3) at 100 to 10,000,000
#          (CB, CL: both; CT: thesis only; CX: S3 with XSET; comma lists, empty for none; CT and CX without the rank
#          check after the loop, which takes minutes at 1e6 nodes on the host: converge.py --rigidity off; CS: the CX
#          runs again with simulation.verlet_skin = SKIN, default 0.5; REP: their progress rows this often, default 20000)
#   pop    bench/population.py (410 worlds on one card): thesis pace and S3
#   cli    warp-lattice run at CN nodes (default 100000,1000000), --preset fast, no bracing: what a user waits for
#   hv     bench/host_views.py at HN nodes (default 100000,1000000): the host's views, a log row both ways
#   popprof bench/population.py --preset fast under cProfile: where the 410 worlds' seconds go
#   over   rule 11 at ON nodes (default 100000,1000000): fast, fast + relax_l0_over 0.01, and that with
#          let_be_holds_l0 off
#   kcache the kernel cache (~/.cache/warp) into $OUT/wkc_* (copy into .wkc/, carry it: nothing compiles cold)
#   wakes  bench/host_wakes.py on the card: the population's resident runs by why they stopped, its wall time
#   compile bench/compile_times.py: each kernel module's cold compile on the card
#   settled rule 12 at SN nodes (default 100000,1000000): fast (rule 12 in the last relax), in every relax, and off
#   trace  bench/wait_trace.py --preset fast at WN nodes (default 1e6; the host drives every iteration): each phase's
#          iterations and rules
#   long   a complete run longer than one call, checkpointed and resumed in the next (LONG=start, then resume)
#   case   one pytest selection (CASE, default test_resident's CUDA dumbbell case) with every thread's stack dumped
#          after TDUMP seconds (default 90) and killed at TCASE (default 150): where a case that does not finish is
#   prof   bench/converge.py --preset fast --rigidity off at PN nodes (default 1e6) under cProfile: the host's share
#          (the states, the fill probe, the list rebuilds' host side), the 40 costliest calls by cumulative time
set -u
if [ ! -d /tmp/site/warp ]; then
  mkdir -p /tmp/site && cat ~/wcache/* ${LAST:-.wgpu_c}/p | xz -d | tar x -C /tmp/site
fi
if [ ! -s /tmp/site/warp/bin/warp-clang.so ]; then
  xz -d -c .wgpu_clang/warp-clang.so.xz > /tmp/site/warp/bin/warp-clang.so || { echo "no warp-clang.so: carry .wgpu_clang"; exit 3; }
fi
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg PYTHONFAULTHANDLER=1
if [ -d .wkc ] && [ ! -d ~/.cache/warp ]; then  # a kernel cache brought back by the kcache mode (carry .wkc)
  mkdir -p ~/.cache && cat .wkc/wkc_* | xz -d | tar x -C ~/.cache && echo "kernel cache restored: $(du -sh ~/.cache/warp)"
fi
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
join() {  # join $OUT/$1*.json into $OUT/$2.json, one entry per file (its name)
  python -c 'import glob, json, sys; out, pre, name = sys.argv[1:]; json.dump({f.rsplit("/", 1)[1][:-5]: json.load(open(f)) for f in sorted(glob.glob(f"{out}/{pre}*.json"))}, open(f"{out}/{name}.json", "w"), indent=1)' "$OUT" "$1" "$2"
}
log() { echo "--- $1: $OUT/$1.log (its last lines)"; grep -v "Warning\|^Module\|^Warp\|^   \|return load" "$OUT/$1.log" | tail -n ${2:-30}; }
variants() {  # variants NAME SIZES "label:--set ..." ...: bench/converge.py --preset fast at each size and variant
  local name=$1 sizes=$2 n v; shift 2
  for n in ${sizes//,/ }; do
    for v in "$@"; do
      PYTHONPATH=$NEW timeout ${TO:-200} python bench/converge.py --device cuda --sizes $n $S3 ${v#*:} \
        --rigidity off --json $R/${name}_${v%%:*}_$n.json >> $OUT/$name.log 2>&1
    done
  done
  join r14/${name}_ $name
  log $name 40
}
NEW=$PWD:/tmp/site
if [ -d .whl ] && [ ! -d /tmp/usd ]; then  # wheels carried beside the parts (usd-core for the suite's USD cases)
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/usd .whl/*.whl
fi
[ -d /tmp/usd ] && NEW=$NEW:/tmp/usd
R=$OUT/r14  # every run's JSON as it ends: a call cut short still brings back what ended
mkdir -p $R
OLD=$PWD/_base:/tmp/site
S3="--preset fast"  # the spacing pace, both still tests, let_be_holds_l0 and the pad stroke bound of 5,000
for mode in ${1//,/ }; do
  echo "=== $mode $(date +%T)"
  case $mode in
    tests) G=${G:-6}; files=(${FILES:-tests/test_*.py})
           for ((g = 0; g < G; g++)); do
             mine=(); for ((i = g; i < ${#files[@]}; i += G)); do mine+=("${files[$i]}"); done
             (WARP_CACHE_PATH=/tmp/wcache_$g PYTHONPATH=$NEW timeout ${T1:-420} python -m pytest -q -rfE \
                -p no:cacheprovider --continue-on-collection-errors -k "${TK:-cuda}" "${mine[@]}" \
                > /tmp/tests_$g.log 2>&1; echo "group $g rc $?" >> /tmp/tests_$g.log) &
           done
           [ "${TR:-420}" != 0 ] && (WARP_CACHE_PATH=/tmp/wcache_refs PYTHONPATH=$NEW timeout ${TR:-420} \
              python bench/reference_runs.py --device cuda --json $OUT/reference_runs_cuda.json > $OUT/refs.log 2>&1
              echo "refs rc $?" >> $OUT/refs.log) &
           wait
           for ((g = 0; g < G; g++)); do echo "##### group $g"; cat /tmp/tests_$g.log; done > $OUT/tests.log
           grep -h "passed\|failed\|rc " /tmp/tests_*.log; log tests 40; [ -f $OUT/refs.log ] && log refs 12 ;;
    step) for n in $(echo ${SZ:-10000,100000,1000000,10000000} | tr , ' '); do
            PYTHONPATH=$OLD timeout ${TS:-150} python _base/bench/step.py --device cuda --sizes $n --scenes cube \
              --variants gather-verlet,queued --iterations 40 --settle 300 --json $R/step_before_$n.json >> $OUT/step.log 2>&1
            PYTHONPATH=$NEW timeout ${TS:-150} python bench/step.py --device cuda --sizes $n --scenes cube \
              --variants graphs,queued --iterations 40 --settle 300 --json $R/step_after_$n.json >> $OUT/step.log 2>&1
          done
          join r14/step_ step
          log step 40 ;;
    pace) for n in $(echo ${CX:-} | tr , ' '); do
            PYTHONPATH=$NEW timeout ${TX:-240} python bench/converge.py --device cuda --sizes $n --pace spacing $S3 \
              ${XSET:-} --rigidity off --report-every ${REP:-20000} --json $R/conv_s3x_$n.json >> $OUT/pace.log 2>&1
          done
          for n in $(echo ${CS:-} | tr , ' '); do  # the same with a wider list skin (the same lattice, fewer rebuilds)
            PYTHONPATH=$NEW timeout ${TX:-240} python bench/converge.py --device cuda --sizes $n --pace spacing $S3 \
              ${XSET:-} --set simulation.verlet_skin=${SKIN:-0.5} --rigidity off --report-every 20000 \
              --json $R/conv_s3skin_$n.json >> $OUT/pace.log 2>&1
          done
          for n in $(echo ${CB-100,10000} | tr , ' '); do
            PYTHONPATH=$OLD timeout ${TC:-120} python _base/bench/converge.py --device cuda --sizes $n \
              --json $R/conv_before_$n.json >> $OUT/pace.log 2>&1
            PYTHONPATH=$NEW timeout ${TC:-120} python bench/converge.py --device cuda --sizes $n --pace thesis \
              --json $R/conv_thesis_$n.json >> $OUT/pace.log 2>&1
            PYTHONPATH=$NEW timeout ${TC:-120} python bench/converge.py --device cuda --sizes $n --pace spacing $S3 \
              --json $R/conv_s3_$n.json >> $OUT/pace.log 2>&1
          done
          for n in $(echo ${CL-100000,1000000} | tr , ' '); do
            PYTHONPATH=$NEW timeout ${TC:-150} python bench/converge.py --device cuda --sizes $n --pace spacing $S3 \
              --json $R/conv_s3_$n.json >> $OUT/pace.log 2>&1
            PYTHONPATH=$NEW timeout ${TC:-150} python bench/converge.py --device cuda --sizes $n --pace thesis \
              --json $R/conv_thesis_$n.json >> $OUT/pace.log 2>&1
          done
          for n in $(echo ${CT:-} | tr , ' '); do
            PYTHONPATH=$NEW timeout ${TC:-150} python bench/converge.py --device cuda --sizes $n --pace thesis --rigidity off --report-every ${REP:-20000} \
              --json $R/conv_thesis_$n.json >> $OUT/pace.log 2>&1
          done
          join r14/conv_ pace
          log pace 40 ;;
    pop) PYTHONPATH=$NEW timeout ${TP:-120} python bench/population.py --device cuda \
           --json $OUT/population_thesis.json >> $OUT/pop.log 2>&1
         PYTHONPATH=$NEW timeout ${TP:-120} python bench/population.py --device cuda --set controller.pace=spacing $S3 \
           --json $OUT/population_s3.json >> $OUT/pop.log 2>&1
         log pop 12 ;;
    prof) PYTHONPATH=$NEW timeout ${TPR:-300} python -m cProfile -o $OUT/prof.out bench/converge.py --device cuda \
            --sizes ${PN:-1000000} --preset fast --rigidity off --report-every 10000 --json $R/prof_${PN:-1000000}.json \
            > $OUT/prof.log 2>&1
          python -c 'import pstats, sys; pstats.Stats(sys.argv[1]).sort_stats("cumulative").print_stats(40)' \
            $OUT/prof.out >> $OUT/prof.log 2>&1
          log prof 60 ;;
    long) # a complete run longer than one call (LN nodes, default 10^7, --preset fast, no bracing): LONG=start runs
          # it until TL seconds (default 540) and SIGTERM checkpoints it in /tmp/long; LONG=resume, in the next call
          # while the machine is still warm (30 s), goes on from there; the report adds up the calls' wall time
          mkdir -p /tmp/long
          from=""; [ "${LONG:-start}" = resume ] && from="--resume /tmp/long/run.ckpt.npz"
          PYTHONPATH=$NEW timeout -s TERM -k 60 ${TL:-540} python -c 'import sys; from warp_lattice.cli import entry
sys.argv[0] = "warp-lattice"; sys.exit(entry())' run cube --nodes ${LN:-10000000} --preset fast --brace skip \
            --device ${LD:-cuda} --report /tmp/long/report.json --checkpoint /tmp/long/run.ckpt.npz $from \
            > $OUT/long_${LONG:-start}.log 2>&1
          echo "long rc $?" >> $OUT/long_${LONG:-start}.log
          cp /tmp/long/report.json $OUT/long_report_${LONG:-start}.json 2>/dev/null
          ls -la /tmp/long; log long_${LONG:-start} 30 ;;
    case) eval "PYTHONPATH=$NEW timeout ${TCASE:-150} python -m pytest -q -p no:cacheprovider --durations=0 \
            -o faulthandler_timeout=${TDUMP:-90} ${CASE:-tests/test_resident.py -k 'cuda and dumbbell'}" \
            > $OUT/case.log 2>&1; echo "case rc $?" >> $OUT/case.log
          log case 80 ;;
    cli) # complete runs as a user starts them (warp-lattice run, a log row every 500 iterations, the report):
         # CN sizes (default 100000,1000000), --preset fast, no bracing; the report and the time of each
         for n in $(echo ${CN:-100000,1000000} | tr , ' '); do
           ( time PYTHONPATH=$NEW timeout ${TCLI:-300} python -c 'import sys; from warp_lattice.cli import entry
sys.argv[0] = "warp-lattice"; sys.exit(entry())' run cube --nodes $n --preset fast --brace skip --device cuda \
               --report $R/cli_report_$n.json ) >> $OUT/cli.log 2>&1
           echo "cli $n rc $?" >> $OUT/cli.log
         done
         log cli 60 ;;
    hv) PYTHONPATH=$NEW timeout ${THV:-200} python bench/host_views.py --device cuda --sizes ${HN:-100000,1000000} \
          --json $R/host_views.json > $OUT/hv.log 2>&1
        log hv 12 ;;
    popprof) PYTHONPATH=$NEW timeout ${TPP:-240} python -m cProfile -o $OUT/popprof.out bench/population.py \
               --device cuda --set controller.pace=spacing $S3 --json $R/population_s3_prof.json > $OUT/popprof.log 2>&1
             python -c 'import pstats, sys; s = pstats.Stats(sys.argv[1]); s.sort_stats("cumulative").print_stats(45); s.sort_stats("tottime").print_stats(20)' \
               $OUT/popprof.out >> $OUT/popprof.log 2>&1
             log popprof 90 ;;
    over) # rule 11 (controller.relax_l0_over) at the sizes where the fast pace ends dense or unfilled (ON, default
          # 100000,1000000): --preset fast as it is, with relax_l0_over = 0.01, and with it and let_be_holds_l0 off
          variants over ${ON:-100000,1000000} "base:" "over:--set controller.relax_l0_over=0.01" \
            "overfree:--set controller.relax_l0_over=0.01 --set controller.let_be_holds_l0=false" ;;
    settled) # rule 12 (controller.refill_settled_check) at SN nodes (default 100000,1000000): --preset fast as it
          # is (rule 12 in the last relax only), in every relax, and off (the 10^6 run then ends with its last
          # relax's refill unchecked and unfilled)
          variants settled ${SN:-100000,1000000} "base:" "all:--set controller.refill_settled_check_last=false" \
            "off:--set controller.refill_settled_check=false" ;;
    wakes) PYTHONPATH=$NEW timeout ${TWK:-240} python bench/host_wakes.py --device cuda --json $R/host_wakes.json \
             > $OUT/wakes.log 2>&1
           log wakes 20 ;;
    compile) PYTHONPATH=$NEW timeout ${TCO:-200} python bench/compile_times.py --device cuda --json $R/compile.json \
               > $OUT/compile.log 2>&1
             log compile 24 ;;
    kcache) # the kernel cache of this call's runs (~/.cache/warp), xz'd in parts of 15 MB under $OUT (at most 8
            # come back): copy them into .wkc/ here (excluded from git) and carry it, so that a fresh machine's
            # first runs compile nothing
            du -sh ~/.cache/warp
            tar cf - -C ~/.cache warp | xz -T0 -6 | split -b 15000000 -a 1 - $OUT/wkc_
            ls -la $OUT/wkc_* ;;
    trace) for n in $(echo ${WN:-1000000} | tr , ' '); do
             PYTHONPATH=$NEW timeout ${TW:-240} python bench/wait_trace.py --device cuda --nodes $n --preset fast \
               --json $R/trace_$n.json >> $OUT/trace.log 2>&1
           done
           log trace 40 ;;
  esac
done
echo "=== end $(date +%T)"
