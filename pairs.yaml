# The agent x reward pairs: one row each, the only place a pair is named. dvc.yaml imports this
# file (`vars`) and makes one train@ and one evaluate@ stage per row; dpwa_cli/layout.py reads it
# for the pipeline's pair names, the agent registry for how each trains, the CLI for its --agent
# and --reward choices and the report for the pair's title. Adding a pair is adding a row (and,
# for a new algorithm, its agent module).
#
#   agent, reward: what `dpwa train --agent --reward` names (the row's name is agent-reward, or
#             transfer-agent-reward for the transfer study, paper §5.3)
#   algorithm: the trainer and its params group (dqn | ppo)
#   variant:  the params group a pair depends on besides its algorithm's: the algorithm's own, a
#             group overlaying it key by key (gail, airl, supervised; paper_code, which also sets
#             its pairs' frame budget), or transfer (the transfer study's goal domains and frame
#             budget)
#   settings: the fields of the algorithm's config the pair fixes (none: the config's defaults)
#   title:    the report's name for it
#   inputs:   the two artifacts only this pair reads, dvc.yaml's dependencies:
#     reward: the reward model of r_Human + log D, or for r_Human alone the code that computes it
#             (the evaluator: success against the user goal, -1 per turn);
#     start:  the policy it starts from: the pretrain stage's warm start (PPO family), or for a DQN
#             trained from scratch the code that initialises its network.
#   DVC cannot interpolate a list of deps (treeverse/dvc#7151), so each pair names exactly two.
pairs:
  dqn-human:
    {agent: dqn, reward: human, algorithm: dqn, variant: dqn, title: DQN(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
  dqn-gan-ae:
    {agent: dqn, reward: gan-ae, algorithm: dqn, variant: dqn, title: DQN(GAN-AE),
     inputs: {reward: models/reward/gan-ae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  dqn-gan-vae:
    {agent: dqn, reward: gan-vae, algorithm: dqn, variant: dqn, title: DQN(GAN-VAE),
     inputs: {reward: models/reward/gan-vae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  wdqn-human:
    {agent: wdqn, reward: human, algorithm: dqn, variant: dqn, settings: {warm_start: remove},
     title: WDQN(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
  wdqn-gan-ae:
    {agent: wdqn, reward: gan-ae, algorithm: dqn, variant: dqn, settings: {warm_start: remove},
     title: WDQN(GAN-AE),
     inputs: {reward: models/reward/gan-ae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  wdqn-gan-vae:
    {agent: wdqn, reward: gan-vae, algorithm: dqn, variant: dqn, settings: {warm_start: remove},
     title: WDQN(GAN-VAE),
     inputs: {reward: models/reward/gan-vae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  wdqn-keep-human:
    {agent: wdqn-keep, reward: human, algorithm: dqn, variant: dqn, settings: {warm_start: keep},
     title: WDQN_keep(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
  wdqn-keep-gan-ae:
    {agent: wdqn-keep, reward: gan-ae, algorithm: dqn, variant: dqn, settings: {warm_start: keep},
     title: WDQN_keep(GAN-AE),
     inputs: {reward: models/reward/gan-ae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  # the paper code's reading of WDQN (docs/paper-code.md §6.4): the expert memory is rule-policy
  # episodes in the training world, not the corpus's human turns
  wdqn-rule-human:
    {agent: wdqn-rule, reward: human, algorithm: dqn, variant: paper_code,
     settings: {warm_start: remove, expert_source: rule}, title: WDQN(Human) · rule experts,
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
  wdqn-rule-gan-ae:
    {agent: wdqn-rule, reward: gan-ae, algorithm: dqn, variant: paper_code,
     settings: {warm_start: remove, expert_source: rule}, title: WDQN(GAN-AE) · rule experts,
     inputs: {reward: models/reward/gan-ae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  wdqn-keep-rule-human:
    {agent: wdqn-keep-rule, reward: human, algorithm: dqn, variant: paper_code,
     settings: {warm_start: keep, expert_source: rule}, title: WDQN_keep(Human) · rule experts,
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
  wdqn-keep-rule-gan-ae:
    {agent: wdqn-keep-rule, reward: gan-ae, algorithm: dqn, variant: paper_code,
     settings: {warm_start: keep, expert_source: rule}, title: WDQN_keep(GAN-AE) · rule experts,
     inputs: {reward: models/reward/gan-ae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  ppo-human:
    {agent: ppo, reward: human, algorithm: ppo, variant: ppo, settings: {reward: env},
     title: PPO(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: models/pretrain}}
  ppo-gan-vae:
    {agent: ppo, reward: gan-vae, algorithm: ppo, variant: ppo, settings: {reward: learned},
     title: PPO(GAN-VAE),
     inputs: {reward: models/reward/gan-vae-full/model.pt, start: models/pretrain}}
  gail-adv:
    {agent: gail, reward: adv, algorithm: ppo, variant: gail, settings: {reward: gail},
     title: GAIL,
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: models/pretrain}}
  airl-adv:
    {agent: airl, reward: adv, algorithm: ppo, variant: airl, settings: {reward: airl},
     title: AIRL,
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: models/pretrain}}
  supervised-tf:
    {agent: supervised, reward: tf, algorithm: ppo, variant: supervised,
     settings: {rl_updates: false}, title: Supervised (teacher forcing),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: models/pretrain}}
  transfer-dqn-human:
    {agent: dqn, reward: human, algorithm: dqn, variant: transfer, title: DQN(Human),
     inputs: {reward: dpwa_cli/multiwoz/evaluator.py, start: dpwa_cli/agents/networks.py}}
  transfer-dqn-gan-vae:
    {agent: dqn, reward: gan-vae, algorithm: dqn, variant: transfer,
     title: DQN_ori(GAN-VAE + FullDomain),
     inputs: {reward: models/reward/gan-vae-full/model.pt, start: dpwa_cli/agents/networks.py}}
  transfer-dqn-gan-vae-nohotel:
    {agent: dqn, reward: gan-vae-nohotel, algorithm: dqn, variant: transfer,
     title: DQN_new(GAN-VAE + NoHotel),
     inputs: {reward: models/reward/gan-vae-nohotel/model.pt, start: dpwa_cli/agents/networks.py}}
  transfer-dqn-gan-vae-full-factored:
    {agent: dqn, reward: gan-vae-full-factored, algorithm: dqn, variant: transfer,
     title: DQN_new(GAN-VAE + FullDomain),
     inputs: {reward: models/reward/gan-vae-fullfactored/model.pt,
              start: dpwa_cli/agents/networks.py}}
  transfer-dqn-gan-vae-nohotel-nodomain:
    {agent: dqn, reward: gan-vae-nohotel-nodomain, algorithm: dqn, variant: transfer,
     title: DQN_new(GAN-VAE + NoHotel + NoDomain),
     inputs: {reward: models/reward/gan-vae-nohotel-nodomain/model.pt,
              start: dpwa_cli/agents/networks.py}}
