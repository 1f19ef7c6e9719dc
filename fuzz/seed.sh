#!/bin/sh
# Seeds the fuzz corpora (fuzz/corpus/<target>/, not in git) from the repository's own inputs.
set -e
cd "$(dirname "$0")/.."
c=fuzz/corpus
mkdir -p $c/slugsin $c/structuredslugs $c/map_toml $c/mission_lang $c/strategy_json
for f in tests/bad_inputs/*.slugsin $(find ../shared/corpus/slugs -name '*.slugsin' -size -8k 2>/dev/null | head -200); do
  cp "$f" $c/slugsin/ 2>/dev/null || true
done
for f in tests/bad_inputs/*.structuredslugs $(find ../shared/corpus/slugs -name '*.structuredslugs' -size -8k 2>/dev/null | head -200); do
  cp "$f" $c/structuredslugs/ 2>/dev/null || true
done
n=0
for f in $(find tests/bad_inputs/missions examples crates/workspace/tests -name '*.toml' ! -name mission.toml -size -16k); do
  n=$((n + 1)); cp "$f" $c/map_toml/seed$n.toml
done
n=0
for f in $(find tests/bad_inputs/missions examples -name '*.spec'); do
  n=$((n + 1)); cp "$f" $c/mission_lang/seed$n.spec
done
n=0
for f in $(find examples crates -name 'strategy.json' -size -64k 2>/dev/null); do
  n=$((n + 1)); cp "$f" $c/strategy_json/seed$n.json
done
printf '{"version":0,"slugs":"dynabs","num_inputs":1,"variables":["x","y"],"nodes":{"0":{"rank":0,"state":[0,1],"trans":[1]},"1":{"rank":1,"state":[1,0],"trans":[0,1]}},"initial":[0]}\n' > $c/strategy_json/tiny.json
echo "seeded: $(ls $c/slugsin | wc -l) slugsin, $(ls $c/structuredslugs | wc -l) structuredslugs, $(ls $c/map_toml | wc -l) maps, $(ls $c/mission_lang | wc -l) missions, $(ls $c/strategy_json | wc -l) strategies"
